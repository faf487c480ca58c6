"""Drives a managed (lifecycle) ROS 2 node through its ``lifecycle_msgs`` services, as
``ros2 lifecycle set`` and ``nav2_lifecycle_manager`` do (neither is among PyPI's ROS 2 wheels).

Run by the ROS 2 environment's Python (rclpy), where the node's DDS reaches:

    python scripts/ros2_lifecycle.py NODE STEP [STEP ...] [--json OUT]

STEP: ``state`` (print the node's state), a transition (``configure``, ``activate``,
``deactivate``, ``cleanup``, ``shutdown``), or ``NAME=VALUE`` (set a parameter; VALUE is YAML:
``every=2``, ``precision=auto``). Each step prints one line; ``--json`` also writes them as a
list of ``{"step", "ok", "state"}``. Exits 1 when a step fails (the steps after it still run),
2 when the node's services do not appear within 30 s.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import threading
from pathlib import Path

import yaml

TRANSITIONS = ("configure", "activate", "deactivate", "cleanup", "shutdown")
WAIT_S = 30.0
CALL_S = 120.0  # configure loads the detector and the network
TEARDOWN_S = 10.0


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("node", help="the node's name, e.g. /socialnav")
    p.add_argument("steps", nargs="+", help="state, a transition, or NAME=VALUE")
    p.add_argument("--json", type=Path, help="write the results here")
    args = p.parse_args()
    for step in args.steps:
        if step != "state" and step not in TRANSITIONS and "=" not in step:
            p.error(f"unknown step {step!r}: state, {', '.join(TRANSITIONS)} or NAME=VALUE")
    import rclpy
    from lifecycle_msgs.msg import Transition
    from lifecycle_msgs.srv import ChangeState, GetState
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter

    rclpy.init()
    node = rclpy.create_node("socialnav_lifecycle_client")
    name = args.node.rstrip("/")
    get = node.create_client(GetState, f"{name}/get_state")
    change = node.create_client(ChangeState, f"{name}/change_state")
    params = node.create_client(SetParameters, f"{name}/set_parameters")
    results, failed = [], False
    try:
        if not (get.wait_for_service(WAIT_S) and change.wait_for_service(WAIT_S)):
            print(f"no lifecycle services of {name} within {WAIT_S:g} s", file=sys.stderr)
            return 2

        def call(client, request):
            future = client.call_async(request)
            rclpy.spin_until_future_complete(node, future, timeout_sec=CALL_S)
            return future.result()

        def state() -> str:
            reply = call(get, GetState.Request())
            return reply.current_state.label if reply is not None else "no reply"

        for step in args.steps:
            if step == "state":
                ok = True
            elif step in TRANSITIONS:
                request = ChangeState.Request()
                request.transition.id = getattr(Transition, f"TRANSITION_{step.upper()}", 0)
                if step == "shutdown":  # from whichever state the node is in
                    request.transition.label = "shutdown"
                reply = call(change, request)
                ok = reply is not None and reply.success
            else:  # NAME=VALUE
                key, value = step.split("=", 1)
                request = SetParameters.Request()
                request.parameters = [
                    Parameter(key, value=yaml.safe_load(value)).to_parameter_msg()
                ]
                params.wait_for_service(WAIT_S)
                reply = call(params, request)
                ok = reply is not None and all(r.successful for r in reply.results)
            now = state() if step != "shutdown" or not ok else "finalized"
            failed |= not ok
            results.append({"step": step, "ok": ok, "state": now})
            print(f"{step}: {'ok' if ok else 'FAILED'}, now {now}", flush=True)
    finally:
        if args.json:  # before the teardown: the results are in whatever it does
            args.json.write_text(json.dumps(results) + "\n")
        # rclpy's teardown once hung after the last step (a test waited 300 s for this
        # process): past TEARDOWN_S it is cut short, with the steps' exit status
        code = 1 if failed else 0
        watchdog = threading.Timer(TEARDOWN_S, os._exit, (code,))
        watchdog.daemon = True  # a teardown that ends lets the process end at once
        watchdog.start()
        node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == "__main__":
    sys.exit(main())
