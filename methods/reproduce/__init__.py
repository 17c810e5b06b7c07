"""The study reproductions: ``pomdp reproduce encoders`` and ``pomdp reproduce belief``, and ``pomdp plot``."""
