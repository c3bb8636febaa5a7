"""The ROS-free pipeline between messages and the core, shared by the node and the bag tools."""

from .config import ParameterError, PipelineConfig, load_parameter_file
from .pipeline import BalancePipeline, CycleResult

__all__ = ["BalancePipeline", "CycleResult", "ParameterError", "PipelineConfig", "load_parameter_file"]
