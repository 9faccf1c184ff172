"""Calibration: turning raw device readings into the stack's joint frame (GELLO offsets so far).

Interactive front ends stay thin; everything here is a pure function over readings, testable without hardware.
"""
