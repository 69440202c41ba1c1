"""robot layer: our own Kuri model, MuJoCo/pybullet backends and the signal player.

    from kuri_customizer.robot.model import urdf_path, mjcf_path, screen_pose
    from kuri_customizer.robot.backends import make_backend
    from kuri_customizer.robot.player import SignalPlayer
    from kuri_customizer.robot.recorder import RecorderOutput
    from kuri_customizer.robot.speaker import SpeakerOutput

See docs/robot.md. Submodules import their heavy packages (mujoco, pybullet, simpleaudio) lazily.
"""
