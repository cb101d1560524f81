"""Shared constants of the ArUco benchmark scripts (make_dataset.py, run_bench.py)."""
import cv2

W, H = 640, 480
# the dictionaries of the dataset, by touchdown's spelling of their names
DICTS = {
    "5x5_1000": cv2.aruco.DICT_5X5_1000,
    "4x4_50": cv2.aruco.DICT_4X4_50,
    "6x6_250": cv2.aruco.DICT_6X6_250,
    "7x7_100": cv2.aruco.DICT_7X7_100,
    "apriltag_36h11": cv2.aruco.DICT_APRILTAG_36h11,
}
# marker side buckets (px) of the report
BUCKETS = [(12, 20), (20, 40), (40, 80), (80, 160), (160, 400)]
