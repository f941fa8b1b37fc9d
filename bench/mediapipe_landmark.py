"""Times MediaPipe's own pose runtime (solutions.pose, model_complexity=0:
pose_landmark_lite.tflite) on one frame, repeated: after the first call the
solution tracks, so each later call is one landmark inference plus
MediaPipe's graph overhead. Prints `median_ms: X`.

usage: mediapipe_landmark.py FRAME N
"""
import statistics
import sys
import time

import cv2
import mediapipe as mp


def main():
    path, n = sys.argv[1], int(sys.argv[2])
    img = cv2.cvtColor(cv2.imread(path), cv2.COLOR_BGR2RGB)
    with mp.solutions.pose.Pose(
        static_image_mode=False,
        model_complexity=0,
        smooth_landmarks=False,
        enable_segmentation=False,
    ) as pose:
        res = pose.process(img)
        if res.pose_landmarks is None:
            print("warning: no person found on the first call", file=sys.stderr)
        times = []
        for _ in range(n):
            t = time.perf_counter()
            pose.process(img)
            times.append((time.perf_counter() - t) * 1000.0)
    print(f"median_ms: {statistics.median(times):.3f}")


if __name__ == "__main__":
    main()
