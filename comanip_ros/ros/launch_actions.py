"""What the package's launch files share (needs ROS 2's ``launch``): the launch ends when the node
cannot start."""

from __future__ import annotations

from launch.actions import EmitEvent, LogInfo, RegisterEventHandler
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown


def end_launch_when_it_fails(process, what: str) -> RegisterEventHandler:
    """The launch ends, saying why, when ``process`` (a launch ``ExecuteProcess`` or ``Node``) exits
    with an error code (the node could not start: a bad parameter, an unreadable file; it exits with
    code 2), rather than keep the other processes running without it. An exit during the launch's own
    shutdown (Ctrl-C) is left alone."""

    def on_exit(event, context):
        if event.returncode == 0 or context.is_shutdown:
            return None
        reason = f"{what} exited with code {event.returncode} (its error is above): ending the launch"
        return [LogInfo(msg=reason), EmitEvent(event=Shutdown(reason=reason))]

    return RegisterEventHandler(OnProcessExit(target_action=process, on_exit=on_exit))


__all__ = ["end_launch_when_it_fails"]
