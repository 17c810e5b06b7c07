"""The top layer: methods that combine collection, policies and evaluation.

``a2d`` (collect better data for the learner, in rounds), ``ppo`` (PPO fine-tuning or from scratch),
``gail`` (adversarial imitation of history embeddings), ``reproduce`` (the studies behind ``results/``)
and ``train_cli`` (``pomdp train``: behaviour cloning with held-out evaluations). Nothing below imports
from here.
"""
