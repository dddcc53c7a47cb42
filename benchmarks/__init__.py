"""vcable_ros benchmarks (issue 6): `make bench` = `python -m benchmarks`.

Measures, side by side in one run, the batch and per-tick kinematic core, the
IK node's pipeline over DDS against a bare rclpy relay, the mobility engine and
its service, bag validation, and each node's peak memory; writes
docs/benchmarks.md and ends with one `bench: ...` line.  Not tests: nothing
here asserts a timing.
"""

from pathlib import Path

# The repository root: the benchmarks run its code and write its docs/.
ROOT = Path(__file__).resolve().parent.parent
