"""Data: the model (:mod:`.model`), readers, the native HDF5 format, validation,
the embedded default recording and the simulator."""

from footnav.data.model import GroundTruth, ImuStream, Recording, SourceInfo, Trajectory
from footnav.data.readers import load_recording

__all__ = ["GroundTruth", "ImuStream", "Recording", "SourceInfo", "Trajectory", "load_recording"]
