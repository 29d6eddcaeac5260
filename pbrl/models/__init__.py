"""Return/reward models and the Bradley-Terry preference model."""
