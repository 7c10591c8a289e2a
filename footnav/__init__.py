"""footnav: foot-mounted inertial navigation.

One data model flows through everything: a :class:`~footnav.data.model.Recording`
goes into an estimator (:mod:`footnav.estimators`), a
:class:`~footnav.data.model.Trajectory` comes out, and :mod:`footnav.eval` turns
trajectories into metrics and figures.

Units inside footnav are SI: seconds, rad/s, m/s² (accelerometers report specific
force), metres, NED navigation frame, quaternions ordered (w, x, y, z) and rotating
body vectors into the navigation frame. Readers convert at the edges.
"""

from footnav.data.model import GroundTruth, ImuStream, Recording, SourceInfo, Trajectory
from footnav.errors import DataError, EstimationError, FootnavError

__version__ = "0.1.0"

__all__ = [
    "DataError",
    "EstimationError",
    "FootnavError",
    "GroundTruth",
    "ImuStream",
    "Recording",
    "SourceInfo",
    "Trajectory",
    "__version__",
]
