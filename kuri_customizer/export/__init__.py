"""Export for deployment: bundles of a user's finalized signals, their validation, and the
robot-side ROS output.

    from kuri_customizer.export import export_bundle, load_bundle_signal, validate_bundle
    path = export_bundle(data_dir, "alice", Path("alice-bundle"))
    problems = validate_bundle(path)
    visual, auditory, kinetic = load_bundle_signal(path, "searching")
"""

from kuri_customizer.export.bundle import export_bundle, load_bundle_signal
from kuri_customizer.export.ros_output import RosOutput, build_goals
from kuri_customizer.export.schema import SCHEMA_VERSION
from kuri_customizer.export.validate import Problem, validate_bundle

__all__ = [
    "SCHEMA_VERSION",
    "Problem",
    "RosOutput",
    "build_goals",
    "export_bundle",
    "load_bundle_signal",
    "validate_bundle",
]
