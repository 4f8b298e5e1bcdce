"""Frames per second of the person pipelines against a bare `cv2.dnn` forward pass.

    python benchmarks/person.py [--frames 150]

On the sample clip's frames resized to 640x360 and 1280x720, times the `person` pipeline
(SSDLite-MobileNetV2, whole frame), `person-hog`, and a bare loop doing blobFromImage +
forward of the same network on the same frames, in the same run. The YOLOX pipelines
(`person-yolox`, `person-aerial`) are timed by person_accuracy.py, with each backend.
The report saw 15 to 25 frames/s for SSD-MobileNet and about 5 for HOG; the goal is 25
frames/s at 640x360 without tiling on 2 cores.
"""

from __future__ import annotations

import argparse
import os
import time
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np

from aerovis.detectors.net import forward, load_net
from aerovis.detectors.profile import load_profile
from aerovis.frame import Frame
from aerovis.pipeline.loader import load_pipeline_file
from aerovis.pipeline.runtime import PipelineRunner
from aerovis.pipeline.shipped import resolve_pipeline

REPO = Path(__file__).resolve().parents[1]


def clip_frames(count: int, size: tuple[int, int]) -> list[np.ndarray]:
    capture = cv2.VideoCapture(str(REPO / "samples" / "red-obstacle.mp4"))
    frames = []
    while len(frames) < count:
        ok, image = capture.read()
        if not ok:
            capture.set(cv2.CAP_PROP_POS_FRAMES, 0)
            continue
        frames.append(cv2.resize(image, size, interpolation=cv2.INTER_AREA))
    return frames


def rate(work: Callable[[np.ndarray], object], frames: list[np.ndarray]) -> float:
    work(frames[0])  # warm-up: first passes allocate
    started = time.perf_counter()
    for image in frames:
        work(image)
    return len(frames) / (time.perf_counter() - started)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=150)
    args = parser.parse_args()
    profile = load_profile("ssdlite-person", REPO)
    net = load_net(profile, REPO)
    runners = {name: PipelineRunner(load_pipeline_file(resolve_pipeline(name)))
               for name in ("person", "person-hog")}
    print(f"{os.cpu_count()} cores, OpenCV {cv2.__version__}, {cv2.getNumThreads()} threads")
    for size in ((640, 360), (1280, 720)):
        frames = clip_frames(args.frames, size)
        bare = rate(lambda image: forward(net, image, profile), frames)
        print(f"{size[0]}x{size[1]}: bare cv2.dnn forward {bare:6.1f} frames/s")
        for name, runner in runners.items():
            count = args.frames if name == "person" else max(20, args.frames // 5)
            fps = rate(lambda image, r=runner: r.process(Frame("bench", 0, None, image)),
                       frames[:count])
            ratio = f" (ratio {fps / bare:.2f})" if name == "person" else ""
            print(f"  {name:<14} {fps:6.1f} frames/s{ratio}")


if __name__ == "__main__":
    main()
