# The candidate pairs with the largest binary entropy of the members' mean P(a > b).
# Needs model.ensemble >= 2. candidates: how many distinct pairs to score (null: all 496).
name: entropy
