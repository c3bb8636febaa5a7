"""The ROS-free pipeline between messages and the core, shared by the node and the bag tools.

Its modules, from the per-cycle flow down to what it is made of:

- ``pipeline.py``: :class:`BalancePipeline`, the per-cycle flow (a joint state, contacts and the base
  state in; the evaluation, its messages and markers out), the time and its backward jumps, the
  run-time parameters and the friction set's schedule; :class:`CycleResult`.
- ``diagnostics.py``: the diagnostic statuses (model, joint_states, contacts, base orientation,
  evaluation, balance, friction set) judged from a ``snapshot.py`` :class:`PipelineSnapshot`, a
  frozen copy of the pipeline's state and of its window of counters (``window.py``).
- ``model.py``: the robot model: where the URDF comes from (parameter, file, topic), its checks,
  and the parts the pipeline makes for a model (analyzer, weighting, merger, base estimator);
  ``model_state.py``: the pipeline's model state, :class:`NoModel` or a :class:`LoadedModel`.
- ``config.py``: the parameters (:class:`PipelineConfig`) and parameter files.
- ``joints.py``: joint states merged by name; ``contacts.py``: which contacts are active;
  ``base.py``: the base orientation and twist.
- ``friction.py``: the friction set beside the evaluations (the node's worker process).
  ``friction_supervisor.py``: that worker's life (started, watched, replaced with a back-off).
"""

from .config import ParameterError, PipelineConfig, load_parameter_file
from .pipeline import BalancePipeline, CycleResult

__all__ = ["BalancePipeline", "CycleResult", "ParameterError", "PipelineConfig", "load_parameter_file"]
