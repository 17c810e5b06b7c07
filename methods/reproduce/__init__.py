"""The study reproductions (``pomdp reproduce encoders``, ``pomdp reproduce belief``) and ``pomdp plot``."""
