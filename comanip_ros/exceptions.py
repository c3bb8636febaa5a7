"""Exceptions raised by comanip_ros.

Every error a user can cause (a bad URDF, an unknown frame, a configuration with NaN, a missing
torque limit ...) is a subclass of :class:`ComanipError`, so shells (node, CLI, bag tools) can
catch one type, report its message and keep serving.
"""


class ComanipError(Exception):
    """Base class of all comanip_ros errors."""


class ModelError(ComanipError):
    """The robot description cannot be loaded or does not fit the request."""


class UnknownJointError(ModelError):
    """A joint name does not exist in the model (or is not a movable joint)."""

    def __init__(self, name: str, available: "list[str] | None" = None):
        self.name = name
        hint = ""
        if available:
            hint = f"; movable joints are: {', '.join(available[:12])}" + (" ..." if len(available) > 12 else "")
        super().__init__(f"unknown joint '{name}'{hint}")


class UnknownFrameError(ModelError):
    """A frame name does not exist in the model."""

    def __init__(self, name: str):
        self.name = name
        super().__init__(f"unknown frame '{name}' (not a link, joint or frame of the model)")


class TorqueLimitError(ModelError):
    """The torque limits (the torque-limit weighting, the feasible sets) need a positive finite effort
    limit (at most ``maximum`` when given) that the joint does not have."""

    def __init__(self, joints: "list[tuple[str, float | None]]", maximum: "float | None" = None, why: str = ""):
        self.joints = [name for name, _ in joints]
        described = ", ".join(f"'{name}' ({'missing' if value is None else value})" for name, value in joints)
        bound = "" if maximum is None else f" of at most {maximum:g} (N m or N)"
        super().__init__(
            f"the torque limits (torque-limit weighting, feasible sets) need a positive finite effort limit{bound} "
            f"for every actuated joint{why}; "
            f"bad: {described}. Give it in the URDF <limit effort=...> or as an override (effort_limits= in the Python "
            f"API, effort_limit_joints/effort_limit_values parameters for the node and the bag tools)"
        )


class ConfigurationError(ComanipError):
    """A configuration or velocity vector has the wrong size or non-finite values."""


class SetTooLargeError(ComanipError, ValueError):
    """A feasible set is too large to compute within a documented bound (the zonotope's facets beyond
    ``zonotope.MAX_FACET_GENERATORS`` generators: O(m^3) memory). A ValueError too, as the zonotope's
    other refusals of its input are."""


class ContactError(ComanipError):
    """A contact is ill-defined (unknown kind, unknown frame)."""


class WeightingError(ComanipError):
    """A weighting is unknown or its parameters are invalid."""


class PlaceholderLimitWarning(UserWarning):
    """Effort limits that look like URDF placeholders rather than real actuator limits."""


class BagError(ComanipError):
    """The bag cannot be analysed: unreadable, corrupt, missing topic, unexpected type ..."""


class OutputError(ComanipError):
    """An output place (folder, file, bag) cannot be written: it is a file, not writable, exists ..."""


class MissingExtraError(ComanipError):
    """An optional dependency of the bag tools is missing, or cannot be imported (it names the pip extra)."""


class ExecutorError(ComanipError):
    """A fleet's executor cannot be used: an unreachable scheduler, a cluster that does not start."""
