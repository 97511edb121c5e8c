"""The sides a picture of samples can show: a dependency-free list, so the CLI's parser stays light."""

__all__ = ["VIEWS"]

#: The views of :func:`surfwbn.render.render_samples_png` (y up, as in OBJ files): ``front``
#: looks along -z, ``back`` along +z, ``side`` along -x, ``top`` down -y; ``iso`` is the front
#: turned 35 degrees about y and tilted 25 degrees down; ``auto`` (the default) is ``iso`` from
#: the front or from the side, whichever face of the bounding box is larger.
VIEWS = ("auto", "front", "back", "side", "top", "iso")
