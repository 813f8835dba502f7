"""Benchmark: one observation of the simulated cell, physics step plus both depth images.

Measures, for a tool pressed on the table (the contact solve is active), the time of one
physics step and of rendering both bubbles' depth images, and the same rendering with
every pixel ray-cast (no coarse-to-fine search) as the baseline, in the same run. Aim:
physics step plus both depth images under 20 ms. `--smoke`: 3 rounds (a check that it
runs; its numbers are not the benchmark's).

    .venv/bin/python benchmarks/sim_step.py [--smoke]
"""

import argparse

from bubble_msgs_py.contract import SIDES
from bubble_sim.cell import CellConfig, SimulatedCell
import numpy as np
from timing import median_ms

ROUNDS = 60


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--smoke', action='store_true', help='3 rounds')
    rounds = 3 if parser.parse_args().smoke else ROUNDS
    cell = SimulatedCell(CellConfig(task='pivoting', tool_id='marker_20'), seed=0)
    cell.command([0.009, 0.01, -0.008, 0.0])
    cell.run_until_settled()
    assert cell.result.in_contact

    def physics():
        cell.state.arm_target = cell.state.arm_target + np.array([0.0, -1e-6, 0.0])
        cell.mechanics.step(cell.state)

    def render(coarse_to_fine):
        def both():
            for side in SIDES:
                camera = cell.cameras[side]
                contact = camera.penetration(cell.tool, cell.tool_pose, cell.state.width,
                                             coarse_to_fine)
                camera.depth_image(camera.deformation(contact), cell.rng)
        return both

    step_ms = median_ms(physics, rounds)
    ours_ms = median_ms(render(True), rounds)
    full_ms = median_ms(render(False), rounds)
    total = step_ms + ours_ms
    print(f'simulated cell, tool marker_20 pressed on the table, median of {rounds}')
    print(f'{"stage":44s} {"ms":>8s} {"x ours":>8s}')
    print(f'{"physics step (quasi-static contact solve)":44s} {step_ms:8.2f}')
    print(f'{"both depth images (ours, coarse-to-fine)":44s} {ours_ms:8.2f}')
    ratio = full_ms / ours_ms
    print(f'{"both depth images (baseline, every ray)":44s} {full_ms:8.2f} {ratio:8.1f}')
    print(f'{"observation: step + both depth images":44s} {total:8.2f}')
    print(f'aim < 20 ms per observation: {"met" if total < 20 else "NOT met"} ({total:.2f} ms)')


if __name__ == '__main__':
    main()
