"""The v1 name of the thesis's loss draw; ``draws`` holds it and the radio streams."""

from commserver.core.draws import loss_draw, seed_key

__all__ = ["loss_draw", "seed_key"]
