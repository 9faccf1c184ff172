"""Chunk execution: action chunks (H x 7 at the action rate) to servo-rate targets through Ruckig, jerk-limited,
preemptible at any tick, with the executed-action tap feeding back what was really sent."""
