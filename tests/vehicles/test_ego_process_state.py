"""Our egos do not depend on what the process ran before: highway-env's own intersection-v0
rewrites ``IDMVehicle``'s class attributes for the whole process, and must change nothing here."""

import subprocess
import sys
import textwrap

_SCRIPT = textwrap.dedent(
    """
    import json, sys
    import gymnasium as gym
    import numpy as np

    if sys.argv[1] == "after-intersection":
        import highway_env  # noqa: F401
        env = gym.make("intersection-v0")
        env.reset(seed=0)
        for _ in range(3):
            env.step(env.action_space.sample())
        env.close()
        from highway_env.vehicle.behavior import IDMVehicle
        assert IDMVehicle.DISTANCE_WANTED == 7 and IDMVehicle.COMFORT_ACC_MAX == 6

    import trustcbf_highway  # noqa: F401  (first import after intersection-v0)
    from trustcbf_highway.vehicles.ego import _IDM_REFERENCE, IDMEgoVehicle

    out = {"reference": [_IDM_REFERENCE.DISTANCE_WANTED, _IDM_REFERENCE.COMFORT_ACC_MAX,
                         _IDM_REFERENCE.COMFORT_ACC_MIN],
           "idm_ego": [IDMEgoVehicle.DISTANCE_WANTED, IDMEgoVehicle.COMFORT_ACC_MAX,
                       IDMEgoVehicle.COMFORT_ACC_MIN]}
    for controller in ("idm", "trust"):
        env = gym.make("trustcbf/merge-v0",
                       config={"controller": controller, "duration": 3.0, "vehicles_count": 3})
        env.reset(seed=3)
        ego = env.unwrapped.controlled_vehicles[0]
        track = []
        for _ in range(15):
            _, _, terminated, truncated, _ = env.step(np.zeros(env.action_space.shape))
            track.append([float(ego.position[0]), float(ego.speed)])
            if terminated or truncated:
                break
        env.close()
        out[controller] = track
    print("RESULT" + json.dumps(out))
    """
)


def _run(mode):
    return subprocess.Popen(
        [sys.executable, "-c", _SCRIPT, mode], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        text=True, env={"SDL_VIDEODRIVER": "dummy", **__import__("os").environ},
    )  # fmt: skip


def _result(proc):
    out, err = proc.communicate(timeout=600)
    assert proc.returncode == 0, err[-2000:]
    import json

    return json.loads(out.split("RESULT", 1)[1])


def test_egos_ignore_highway_envs_global_idm_parameters():
    fresh, after = _run("fresh"), _run("after-intersection")
    clean, dirty = _result(fresh), _result(after)
    assert dirty["reference"] == clean["reference"] == [10.0, 3.0, -5.0]
    assert dirty["idm_ego"] == clean["idm_ego"] == [10.0, 3.0, -5.0]
    assert dirty["idm"] == clean["idm"]
    assert dirty["trust"] == clean["trust"]
