"""tamp_ocp's web viewer (viser): ``python -m viz PATH`` plays a TAMP run written by ``run.py mode=plan``.

It consumes saved files only; nothing in ``tamp_ocp/`` imports it (tests/test_layers.py). Modules:
:mod:`viz.recording` reads and checks a run, :mod:`viz.scenes` draws each domain from the project's models,
:mod:`viz.app` is the server and its GUI, :mod:`viz.metrics` a training run's plots, :mod:`viz.labelling` the labelling interface of the report's §2.3.3."""

from tamp_ocp.workers.labels import LabelFile, LabelsError
from viz.app import RunViewer, Viewer, ViewerError
from viz.labelling import Labeller
from viz.recording import Recording, RecordingError, load_recording

__all__ = ["Viewer", "RunViewer", "ViewerError", "Labeller", "LabelFile", "LabelsError", "Recording", "RecordingError", "load_recording"]
