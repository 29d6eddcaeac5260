# The candidate pairs on which the ensemble's members disagree most: std over members of P_k(a > b).
# Needs model.ensemble >= 2. candidates: how many distinct pairs to score (null: all 496).
name: disagreement
