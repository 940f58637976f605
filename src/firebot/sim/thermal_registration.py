"""Camera geometry and the registration of the thermal image onto the colour camera's pixels.

Registration uses the calibration the robot knows (intrinsics from each camera's fovy and
resolution, extrinsics from the two camera poses in the model) and the colour camera's depth:
each colour pixel is back-projected with its depth, moved into the thermal camera's frame,
projected, and the thermal image is sampled there bilinearly (``cv2.remap``). Unlike a fixed
homography this is right at every distance; it is wrong only where the thermal camera cannot see
what the colour camera sees: beside a near object the colour camera sees the floor behind it
while the thermal camera, 3 cm away, sees the object. :func:`thermal_occlusion` finds those
pixels with a z-buffer in the thermal image (a survivor's legs 0.4 m from the camera threw a
2 m "body" at her temperature onto the floor 2.5 m away, seed 355).

Conventions: camera frames are OpenCV's (x right, y down, z forward); a pose is the camera's
position in the world and the rotation whose columns are its axes in world coordinates. Pixel
(row, col) has its centre at continuous image coordinates (col + 0.5, row + 0.5).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

# MuJoCo cameras: x right, y up, looking along −z. OpenCV: x right, y down, looking along +z.
_MUJOCO_TO_OPENCV = np.diag([1.0, -1.0, -1.0])


@dataclass(frozen=True)
class CameraIntrinsics:
    """A pinhole camera without distortion (MuJoCo renders ideal pinholes)."""

    width: int
    height: int
    fx: float
    """Focal length in pixels along columns."""
    fy: float
    cx: float
    """Principal point, continuous image coordinates (pixel centres at index + 0.5)."""
    cy: float

    @classmethod
    def from_fovy(cls, width: int, height: int, fovy_deg: float) -> CameraIntrinsics:
        """MuJoCo's camera model: ``fovy`` spans the image height, square pixels, centred."""
        f = (height / 2.0) / math.tan(math.radians(fovy_deg) / 2.0)
        return cls(int(width), int(height), f, f, width / 2.0, height / 2.0)

    @property
    def matrix(self) -> np.ndarray:
        """K (3, 3)."""
        return np.array([[self.fx, 0, self.cx], [0, self.fy, self.cy], [0, 0, 1.0]])

    @property
    def horizontal_fov_deg(self) -> float:
        return math.degrees(2 * math.atan(self.width / 2.0 / self.fx))

    def ray_directions(self) -> np.ndarray:
        """(H, W, 3) float32 rays with z = 1 through each pixel centre (camera frame)."""
        cols = (np.arange(self.width, dtype=np.float32) + 0.5 - self.cx) / self.fx
        rows = (np.arange(self.height, dtype=np.float32) + 0.5 - self.cy) / self.fy
        rays = np.ones((self.height, self.width, 3), np.float32)
        rays[..., 0] = cols[None, :]
        rays[..., 1] = rows[:, None]
        return rays

    def range_per_depth(self) -> np.ndarray:
        """(H, W) float32: distance along the ray per metre of z-depth, √(1 + x² + y²)."""
        return np.linalg.norm(self.ray_directions(), axis=-1)


@dataclass(frozen=True)
class CameraPose:
    """Where a camera is: ``position`` (3,) m world, ``rotation`` (3, 3) camera-to-world (OpenCV axes)."""

    position: np.ndarray
    rotation: np.ndarray

    @classmethod
    def of_camera(cls, data: mujoco.MjData, camera_id: int) -> CameraPose:
        """The pose of a MuJoCo camera after ``mj_forward`` / ``mj_kinematics``."""
        rotation_mujoco = data.cam_xmat[camera_id].reshape(3, 3)
        return cls(
            position=data.cam_xpos[camera_id].copy(),
            rotation=rotation_mujoco @ _MUJOCO_TO_OPENCV,
        )


def back_project(depth: np.ndarray, intrinsics: CameraIntrinsics) -> np.ndarray:
    """(H, W) z-depth (m) → (H, W, 3) float32 points in the camera frame."""
    return intrinsics.ray_directions() * np.asarray(depth, np.float32)[..., None]


def camera_to_world(points: np.ndarray, pose: CameraPose) -> np.ndarray:
    """(..., 3) camera-frame points → world points (float32)."""
    return (points @ pose.rotation.T.astype(np.float32)) + pose.position.astype(np.float32)


def _into_thermal_image(depth, colour: CameraIntrinsics, colour_pose: CameraPose,
                        thermal: CameraIntrinsics, thermal_pose: CameraPose):
    """Each colour pixel's surface in the thermal camera: its depth there z, m, and its continuous
    thermal image coordinates (u, v) (pixel centres at index + 0.5), each (H, W), with (H, W)
    bool ``present``: it has depth and lies in front of the thermal camera (elsewhere z, u, v
    are meaningless)."""
    depth = np.asarray(depth, np.float32)
    if depth.shape != (colour.height, colour.width):
        raise ValueError(
            f"depth image shape {depth.shape} does not match the colour camera's "
            f"{colour.height}×{colour.width} (rows × columns)"
        )
    # colour camera frame → thermal camera frame in one affine step: p_t = Rᵀ_t R_c p_c + Rᵀ_t (t_c − t_t)
    rotation = (thermal_pose.rotation.T @ colour_pose.rotation).astype(np.float32)
    offset = (thermal_pose.rotation.T @ (colour_pose.position - thermal_pose.position)).astype(
        np.float32
    )
    points = back_project(np.nan_to_num(depth, nan=0.0), colour) @ rotation.T + offset
    z = points[..., 2]
    present = np.isfinite(depth) & (depth > 0) & (z > 1e-6)
    safe_z = np.where(present, z, 1.0)  # guard: missing pixels would divide by 0
    u = thermal.fx * points[..., 0] / safe_z + thermal.cx
    v = thermal.fy * points[..., 1] / safe_z + thermal.cy
    return z, u, v, present


def registration_maps(
    depth: np.ndarray,
    colour: CameraIntrinsics,
    colour_pose: CameraPose,
    thermal: CameraIntrinsics,
    thermal_pose: CameraPose,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Where each colour pixel falls in the thermal image.

    ``depth`` (H, W) is the colour camera's z-depth, m (0 or NaN = missing). Returns
    ``map_cols, map_rows`` (H, W) float32 thermal pixel-index coordinates for ``cv2.remap`` and
    ``inside`` (H, W) bool: depth present, in front of the thermal camera and inside its image.
    """
    _, u, v, present = _into_thermal_image(depth, colour, colour_pose, thermal, thermal_pose)
    map_cols, map_rows = u - 0.5, v - 0.5
    inside = (
        present
        & (map_cols >= -0.5)
        & (map_cols <= thermal.width - 0.5)
        & (map_rows >= -0.5)
        & (map_rows <= thermal.height - 0.5)
    )
    map_cols[~present] = -1e4  # far outside: remap returns the border value there
    map_rows[~present] = -1e4
    return map_cols.astype(np.float32), map_rows.astype(np.float32), inside


def thermal_occlusion(
    depth: np.ndarray,
    colour: CameraIntrinsics,
    colour_pose: CameraPose,
    thermal: CameraIntrinsics,
    thermal_pose: CameraPose,
    margin_m: float = 0.1,
    margin_per_m2: float = 0.03,
) -> np.ndarray:
    """(H, W) bool: colour pixels whose surface the thermal camera does not see.

    Every colour pixel with depth is moved into the thermal camera's frame; per thermal pixel the
    nearest of them (a z-buffer) is what the thermal camera sees there. A colour pixel farther
    than that by more than ``margin_m`` + ``margin_per_m2`` · z² lies behind something nearer in
    the thermal view: its thermal sample is that nearer thing's. The z² term is six times the
    D435's depth noise (σ_z = 0.0047 z², ``RGBDCameraConfig.depth_noise_std``) and covers a floor
    seen at a grazing angle, whose depth changes by 0.5 m within one thermal pixel at 5 m.
    Pixels without depth (0 or NaN) are never occluded and occlude nothing.
    """
    z, u, v, present = _into_thermal_image(depth, colour, colour_pose, thermal, thermal_pose)
    cols, rows = np.floor(u).astype(np.int64), np.floor(v).astype(np.int64)
    seen = present & (cols >= 0) & (cols < thermal.width) & (rows >= 0) & (rows < thermal.height)
    flat = rows[seen] * thermal.width + cols[seen]
    nearest = np.full(thermal.height * thermal.width, np.inf, np.float32)
    np.minimum.at(nearest, flat, z[seen])
    occluded = np.zeros(present.shape, bool)
    occluded[seen] = z[seen] > nearest[flat] + margin_m + margin_per_m2 * np.square(z[seen])
    return occluded


def warp(image: np.ndarray, map_cols: np.ndarray, map_rows: np.ndarray, nearest: bool = False):
    """Sample ``image`` (h, w) at the maps (bilinear, or nearest for labels); outside → NaN / −1."""
    import cv2

    image = np.asarray(image)
    if nearest:
        return cv2.remap(
            image.astype(np.float32),
            map_cols,
            map_rows,
            interpolation=cv2.INTER_NEAREST,
            borderMode=cv2.BORDER_CONSTANT,
            borderValue=-1.0,
        ).astype(np.int32)
    return cv2.remap(
        image.astype(np.float32),
        map_cols,
        map_rows,
        interpolation=cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_REPLICATE,
    )


def register_thermal(
    thermal: np.ndarray,
    depth: np.ndarray,
    colour: CameraIntrinsics,
    colour_pose: CameraPose,
    thermal_intrinsics: CameraIntrinsics,
    thermal_pose: CameraPose,
    hole_depth_m: float | None = None,
    nearest: bool = False,
) -> tuple[np.ndarray, np.ndarray]:
    """The thermal image (h, w) resampled onto the colour camera's pixels.

    Returns ``(registered (H, W) float32, inside (H, W) bool)``; outside ``inside`` the value is
    NaN (labels: −1). ``hole_depth_m``: depth used where the depth image is missing (e.g. the
    median of the measured depth), so holes still get a thermal value (approximate: its parallax
    error is f_t·b·|1/z − 1/z_hole| pixels, < 1 thermal pixel beyond 2 m at a 3 cm baseline).
    """
    thermal = np.asarray(thermal)
    if thermal.shape != (thermal_intrinsics.height, thermal_intrinsics.width):
        raise ValueError(
            f"thermal image shape {thermal.shape} does not match the thermal camera's "
            f"{thermal_intrinsics.height}×{thermal_intrinsics.width} (rows × columns)"
        )
    depth = np.asarray(depth, np.float32)
    if hole_depth_m is not None:
        depth = np.where(np.isfinite(depth) & (depth > 0), depth, np.float32(hole_depth_m))
    map_cols, map_rows, inside = registration_maps(
        depth, colour, colour_pose, thermal_intrinsics, thermal_pose
    )
    registered = warp(thermal, map_cols, map_rows, nearest=nearest)
    if nearest:
        registered[~inside] = -1
    else:
        registered[~inside] = np.nan
    return registered, inside


def mask_iou(a: np.ndarray, b: np.ndarray) -> float:
    """Intersection over union of two boolean masks (NaN when both are empty)."""
    union = np.count_nonzero(a | b)
    return float(np.count_nonzero(a & b) / union) if union else float("nan")
