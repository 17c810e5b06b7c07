"""A2D: rounds of collecting with an expert adapted to the learner, then behaviour cloning on that data."""
