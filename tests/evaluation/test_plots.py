"""The protocol's bar chart: the title inside the image, bars as tall as the success rates."""

import cv2
import numpy as np

from stack.evaluation.plots import _COLOURS, PLOT_HEIGHT, bar_chart


def _summary(rates):
    return {"R1": {"step_limit": 300, "variants": {
        name: {"success_rate": r, "wilson95": [max(0.0, r - 0.1), min(1.0, r + 0.1)], "label": name}
        for name, r in rates.items()}}}


def test_a_long_title_widens_the_image_instead_of_running_off_its_edge(tmp_path):
    title = "Real-robot tasks on the twin: success under the task's step limit, one train seed"
    image = cv2.imread(str(bar_chart(_summary({"actmem": 0.4, "base": 0.0}), tmp_path / "c.png", title)))
    band = image[8:36]  # the title's row
    assert np.all(band[:, -8:] == 255)  # a white margin right of the last letter
    assert np.any(band[:, image.shape[1] // 2:] < 200)  # and the title reaches past the middle


def test_bar_heights_follow_the_success_rates(tmp_path):
    image = cv2.imread(str(bar_chart(_summary({"actmem": 0.8, "base": 0.2}), tmp_path / "c.png")))
    first = np.all(image == _COLOURS[0], axis=2)  # each variant's bar colour
    second = np.all(image == _COLOURS[1], axis=2)
    assert first.sum(axis=0).max() == int(PLOT_HEIGHT * 0.8) + 1  # px, the column through the bar
    assert second.sum(axis=0).max() == int(PLOT_HEIGHT * 0.2) + 1
