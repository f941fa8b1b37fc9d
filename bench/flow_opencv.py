#!/usr/bin/env python3
"""Times OpenCV DIS optical flow on one frame pair (helper of flow_vs_opencv.sh).

usage: flow_opencv.py A.png B.png N PRESET...   (PRESET: ULTRAFAST FAST MEDIUM)
Prints one line per preset: `<PRESET> median_ms: X p10_ms: X p90_ms: X min_ms: X`.
Single thread (cv2.setNumThreads(1)); pin the process with taskset.
"""
import sys
import time

import cv2
import numpy as np


def main() -> None:
    a_path, b_path, n = sys.argv[1], sys.argv[2], int(sys.argv[3])
    presets = sys.argv[4:] or ["FAST", "ULTRAFAST"]
    cv2.setNumThreads(1)
    a = cv2.imread(a_path, cv2.IMREAD_GRAYSCALE)
    b = cv2.imread(b_path, cv2.IMREAD_GRAYSCALE)
    for name in presets:
        dis = cv2.DISOpticalFlow_create(getattr(cv2, f"DISOPTICAL_FLOW_PRESET_{name}"))
        for _ in range(3):
            dis.calc(a, b, None)
        times = []
        for _ in range(n):
            t = time.perf_counter()
            dis.calc(a, b, None)
            times.append((time.perf_counter() - t) * 1e3)
        t = np.array(times)
        print(
            f"DIS_{name} median_ms: {np.median(t):.3f} p10_ms: {np.percentile(t, 10):.3f} "
            f"p90_ms: {np.percentile(t, 90):.3f} min_ms: {t.min():.3f}"
        )


if __name__ == "__main__":
    main()
