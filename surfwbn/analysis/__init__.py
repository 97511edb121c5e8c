"""Analysis of point sets: spacing statistics, spectra and reference sets (pure, no plotting).

- :mod:`.spacing`: nearest-neighbour spacing relative to d_hex, capacity, coverage,
  conflicts ratios;
- :mod:`.order`: six-fold orientational order (Q6), planar and on a surface;
- :mod:`.plane_spectrum`: PSA-style spectra of planar sets on the unit torus, and their
  low-frequency power;
- :mod:`.dda`: differential domain analysis (DDA) of samples on a surface;
- :mod:`.reference`: reference point sets with known spacing and spectra;
- :mod:`.report`: every statistic of one point set on a prepared domain.
"""

# each module lists its public names; the package re-exports them all
# (the modules by other names: the function plane_spectrum hides its module)
from . import dda as _dda
from . import order as _order
from . import plane_spectrum as _plane_spectrum
from . import reference as _reference
from . import report as _report
from . import spacing as _spacing
from .dda import *  # noqa: F403
from .order import *  # noqa: F403
from .plane_spectrum import *  # noqa: F403
from .reference import *  # noqa: F403
from .report import *  # noqa: F403
from .spacing import *  # noqa: F403

__all__ = [
    *_spacing.__all__,
    *_order.__all__,
    *_plane_spectrum.__all__,
    *_dda.__all__,
    *_reference.__all__,
    *_report.__all__,
]
