"""GAIL on BC-encoder embeddings of frame-stack histories (CleanRL style): ``main(Args(...))``."""

from .gail import Args, Discriminator, main

__all__ = ["Args", "Discriminator", "main"]
