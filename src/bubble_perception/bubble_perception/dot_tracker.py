"""Sensor evaluation (appendix A.1): track the membrane's printed dots and measure their motion.

Dots are found by Gaussian-weighted adaptive thresholding of the infrared image and their
contours; they are followed from a reference (undeformed) image to a deformed one with
Gunnar Farneback's dense optical flow; each dot's 3-D position comes from the depth image
in both states, and its deformation is the distance between the two. The sensor's
deformation figure is the mean of the 5% of dots that deform most.

IR images come as the drivers publish them, `mono16` (pico_flexx_driver) or `mono8`
(pmd-royale-ros's grey image); both are scaled to 8 bits over their valid range. Distorted
images (a lens model in camera_info) are tracked as they are, and the dots' pixels are
undistorted before back-projection.
"""

from dataclasses import dataclass

from bubble_perception.undistortion import Undistorter
import cv2
import numpy as np


@dataclass(frozen=True)
class DotTrackerParams:
    """Detection and flow settings (pixels unless noted)."""

    block_size: int = 15          # adaptive-threshold neighbourhood (odd)
    threshold_offset: float = 8.0  # how much darker than its neighbourhood a dot is
    min_area: float = 4.0
    max_area: float = 200.0
    top_fraction: float = 0.05


@dataclass
class DotDeformation:
    """Per-dot results: positions (N, 2) px in both images, deformations (N,) m."""

    reference_px: np.ndarray
    deformed_px: np.ndarray
    deformation: np.ndarray

    def top_mean(self, fraction=0.05):
        """Return the mean deformation (m) of the `fraction` of dots that deform most."""
        if len(self.deformation) == 0:
            return float('nan')
        count = max(1, int(round(fraction * len(self.deformation))))
        return float(np.sort(self.deformation)[-count:].mean())


def to_8bit(ir):
    """Return an IR image (H, W) of any depth scaled to uint8 over its valid range."""
    ir = np.asarray(ir, dtype=np.float64)
    valid = ir > 0
    if not valid.any():
        return np.zeros(ir.shape, np.uint8)
    low, high = np.percentile(ir[valid], [1, 99])
    return np.clip((ir - low) / max(high - low, 1e-9) * 255, 0, 255).astype(np.uint8)


def detect_dots(ir, params=DotTrackerParams()):
    """Return dot centroids (N, 2) px (x, y) of an IR image: dark blobs on the membrane."""
    image = to_8bit(ir)
    binary = cv2.adaptiveThreshold(image, 255, cv2.ADAPTIVE_THRESH_GAUSSIAN_C,
                                   cv2.THRESH_BINARY_INV, params.block_size,
                                   params.threshold_offset)
    binary[np.asarray(ir) <= 0] = 0  # no dots off the membrane
    contours, _ = cv2.findContours(binary, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    centres = []
    for contour in contours:
        moments = cv2.moments(contour)
        if params.min_area <= moments['m00'] <= params.max_area:
            centres.append((moments['m10'] / moments['m00'], moments['m01'] / moments['m00']))
    return np.array(centres, dtype=np.float64).reshape(-1, 2)


def track_dots(reference_ir, deformed_ir, reference_dots):
    """Return the dots' positions (N, 2) px in the deformed image, by Farneback flow."""
    flow = cv2.calcOpticalFlowFarneback(to_8bit(reference_ir), to_8bit(deformed_ir), None,
                                        pyr_scale=0.5, levels=3, winsize=15, iterations=3,
                                        poly_n=5, poly_sigma=1.2, flags=0)
    x = np.clip(np.round(reference_dots[:, 0]).astype(int), 0, flow.shape[1] - 1)
    y = np.clip(np.round(reference_dots[:, 1]).astype(int), 0, flow.shape[0] - 1)
    return reference_dots + flow[y, x]


def _back_project(pixels, depth, intrinsics):
    """Return points (N, 3) m and valid (N,) of pixels (N, 2) of a (distorted) image."""
    x = np.clip(np.round(pixels[:, 0]).astype(int), 0, depth.shape[1] - 1)
    y = np.clip(np.round(pixels[:, 1]).astype(int), 0, depth.shape[0] - 1)
    z = depth[y, x]
    # the depth is read where the dot is seen; its ray is the lens-corrected one
    ideal = Undistorter().undistort_points(pixels, intrinsics)
    return np.stack([(ideal[:, 0] - intrinsics.cx) / intrinsics.fx * z,
                     (ideal[:, 1] - intrinsics.cy) / intrinsics.fy * z, z], -1), z > 0


def dot_deformation(reference_ir, deformed_ir, reference_depth, deformed_depth, intrinsics,
                    params=DotTrackerParams()):
    """Return the `DotDeformation` between a reference and a deformed state of a membrane.

    IR images (H, W) of any integer depth (mono16 or mono8); depth images (H, W) in metres
    (0 = invalid), in the IR images' pixel grid; `intrinsics` a PinholeIntrinsics, whose
    lens model, if any, undistorts the dots' rays. Dots whose depth is invalid in either
    state are left out.
    """
    reference_px = detect_dots(reference_ir, params)
    if len(reference_px) == 0:
        return DotDeformation(reference_px, reference_px, np.zeros(0))
    deformed_px = track_dots(reference_ir, deformed_ir, reference_px)
    before, ok_before = _back_project(reference_px, np.asarray(reference_depth), intrinsics)
    after, ok_after = _back_project(deformed_px, np.asarray(deformed_depth), intrinsics)
    keep = ok_before & ok_after
    return DotDeformation(reference_px[keep], deformed_px[keep],
                          np.linalg.norm(after[keep] - before[keep], axis=1))


def _load_image(path, depth=False):
    """Load an IR or depth image file: .npy (depth in m), or a 16-bit PNG (depth in mm)."""
    from pathlib import Path
    path = Path(path)
    if path.suffix == '.npy':
        image = np.load(path)
    else:
        image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if image is None:
            raise ValueError(f'{path}: not a readable image')
        if depth:
            image = image.astype(np.float64) / 1000.0
    if image.ndim != 2:
        raise ValueError(f'{path}: expected a single-channel image, got shape {image.shape}')
    return image


def _bag_frames(path, side):
    """Yield (stamp ns, IR, depth m) of one bubble from a bag, and its intrinsics first."""
    from bubble_msgs_py import contract
    from bubble_msgs_py.bag import BagReader
    from bubble_msgs_py.camera_info import camera_info_to_intrinsics
    from bubble_msgs_py.image import depth_image_to_metres, image_to_numpy
    from bubble_msgs_py.stamp import time_to_ns
    topics = [contract.IR_IMAGE[side].name, contract.DEPTH_IMAGE[side].name,
              contract.CAMERA_INFO[side].name]
    depth_by_stamp, intrinsics = {}, None
    with BagReader(path) as reader:
        missing = [t for t in topics if t not in reader.topics]
        if missing:
            raise ValueError(f'{path}: no {", ".join(missing)} in the bag')
        pending = []
        for message in reader.messages(topics):
            stamp = time_to_ns(message.data.header.stamp)
            if message.topic == topics[2]:
                intrinsics = camera_info_to_intrinsics(message.data)
            elif message.topic == topics[1]:
                depth_by_stamp[stamp] = depth_image_to_metres(message.data).copy()
            else:
                pending.append((stamp, image_to_numpy(
                    message.data, expect_encoding=contract.IR_ENCODINGS).copy()))
            while pending and pending[0][0] in depth_by_stamp and intrinsics is not None:
                stamp, ir = pending.pop(0)
                yield intrinsics, stamp, ir, depth_by_stamp[stamp]


def main(argv=None):
    """`dot_tracker`: the A.1 sensor evaluation from image files or from a bag."""
    import argparse
    import sys
    from bubble_msgs_py.bag import BagError
    from bubble_msgs_py.camera_info import PICOFLEXX_NOMINAL, PinholeIntrinsics
    parser = argparse.ArgumentParser(
        prog='dot_tracker', description=__doc__.split('\n')[0],
        epilog='Files: IR as 16- or 8-bit PNG or .npy; depth as .npy (m) or 16-bit PNG (mm). '
               'Bag: the first IR frame of a side (empty membranes) is the reference.')
    parser.add_argument('--bag', help='a bag with the IR, depth and camera_info topics')
    parser.add_argument('--side', choices=['left', 'right'], default='left')
    parser.add_argument('--reference-ir')
    parser.add_argument('--deformed-ir')
    parser.add_argument('--reference-depth')
    parser.add_argument('--deformed-depth')
    parser.add_argument('--intrinsics', nargs=4, type=float, metavar=('FX', 'FY', 'CX', 'CY'),
                        help='camera intrinsics for image files (default: PicoFlexx nominal)')
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    files = (args.reference_ir, args.deformed_ir, args.reference_depth, args.deformed_depth)
    try:
        if args.bag:
            reference = None
            for intrinsics, stamp, ir, depth in _bag_frames(args.bag, args.side):
                if reference is None:
                    reference = (ir, depth)
                    continue
                result = dot_deformation(reference[0], ir, reference[1], depth, intrinsics)
                print(f'{stamp / 1e9:.3f} s: {len(result.deformation)} dots, top 5% mean '
                      f'deformation {result.top_mean() * 1e3:.2f} mm')
            if reference is None:
                raise ValueError(f'{args.bag}: no IR frame with its depth image')
            return 0
        if not all(files):
            parser.error('give --bag, or all four of --reference-ir, --deformed-ir, '
                         '--reference-depth and --deformed-depth')
        ref_ir, def_ir = _load_image(files[0]), _load_image(files[1])
        ref_depth, def_depth = _load_image(files[2], True), _load_image(files[3], True)
        intrinsics = PICOFLEXX_NOMINAL
        if args.intrinsics:
            fx, fy, cx, cy = args.intrinsics
            intrinsics = PinholeIntrinsics(ref_ir.shape[1], ref_ir.shape[0], fx, fy, cx, cy)
        result = dot_deformation(ref_ir, def_ir, ref_depth, def_depth, intrinsics)
        print(f'{len(result.deformation)} dots, top 5% mean deformation '
              f'{result.top_mean() * 1e3:.2f} mm, largest {result.deformation.max() * 1e3:.2f} mm')
        return 0
    except (ValueError, OSError, BagError) as err:
        print(f'error: {err}')
        return 1


if __name__ == '__main__':
    raise SystemExit(main())
