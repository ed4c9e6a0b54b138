#include "cli/commands.hpp"

namespace pickcell::cli {

std::string mainUsage() {
  return R"(usage: pickcell COMMAND [ARGS]

Camera-to-robot calibration for a vision-guided picking cell.

commands:
  calibrate DATASET     calibrate camera and robot from a dataset directory
  verify DATASET        check a calibration on samples it was not computed from
  detect DATASET        export the detected points and each view's camera_T_target
  import-visp SRC OUT   convert ViSP's hand-eye example data into a dataset directory
  plan                  plan the robot poses to record for an eye-to-hand calibration
  registers             print the Modbus register map and result codes for the PLC

Run 'pickcell COMMAND --help' for a command's options.
Exit codes: 0 success, 1 no result (calibration or check failed), 2 usage or input error.
)";
}

std::string calibrateUsage() {
  return R"(usage: pickcell calibrate DATASET [--out FILE] [--intrinsics fixed|refine|estimate] [--json]

Detects the target in every image of DATASET (target.yaml, poses.csv, optional camera.yaml and
dataset.yaml), solves for the camera and target poses by least squares on pixel reprojection
error, and writes the calibration file.

options:
  --out FILE        calibration file to write (default DATASET/calibration.yaml); written
                    atomically: on any error no file is created or replaced
  --intrinsics M    fixed: use camera.yaml as is; refine: start from camera.yaml and refine;
                    estimate: estimate from the same images. Default: fixed if camera.yaml says
                    calibrated: true, refine if calibrated: false, estimate without camera.yaml
  --json            print the result as JSON on stdout instead of the summary table

The detections are kept in FILE's name with .detections.json (default
DATASET/calibration.detections.json); verify, detect and later runs reuse an image's detection
while its bytes, target.yaml and the pickcell build are unchanged, and say how many they reused.
)";
}

std::string verifyUsage() {
  return R"(usage: pickcell verify DATASET --calibration FILE [--json]
       pickcell verify DATASET --leave-one-out [--intrinsics fixed|refine|estimate] [--json]

Accuracy check: from each image, predict the flange pose through the calibration
(base_T_camera * camera_T_target * inverse(flange_T_target), or the eye-in-hand chain) and compare
it with the pose recorded in poses.csv. Prints per sample and as max |error| and RMS: dx, dy, dz
(mm), droll, dpitch, dyaw (deg), position error (mm) and rotation angle (deg).

options:
  --calibration FILE  the calibration file to check; DATASET should hold samples that were not
                      used to compute it
  --leave-one-out     calibrate without sample k and check on sample k, for every k (for small
                      sets); --intrinsics as for calibrate
  --json              print {"samples", "skipped", "max_abs", "rms", ...} as JSON on stdout
)";
}

std::string detectUsage() {
  return R"(usage: pickcell detect DATASET [--json]

Detects the target in every image of DATASET (or reuses DATASET/calibration.detections.json, see
calibrate) and, with camera.yaml, solves each view's camera_T_target by PnP (without camera.yaml:
the points only). Prints one line per image: found or why not, the number of points, the PnP RMS.
Exit code 1 when the target is found in no image.

options:
  --json   {format: "pickcell-detect-1", dataset, camera, found, total, images: [{image, found,
           failure, image_points: [[u, v], ...] (px), object_indices, object_points_mm:
           [[x, y, z], ...] (target frame), camera_T_target: 4x4 rows (mm) or null, rms_px}]}
)";
}

std::string importVispUsage() {
  return R"(usage: pickcell import-visp SRC_DIR OUT_DIR [--mount eye_to_hand|eye_in_hand] [--no-copy] [--force]

Converts ViSP's hand-eye calibration data (franka_pose_rPe_N.yaml, franka_image-N.png,
franka_camera.xml, apriltag-data.txt or chessboard-data.txt) into a pickcell dataset directory:
poses.csv in pose_format xyz_m_thetau, camera.yaml (calibrated: true), target.yaml, dataset.yaml.
An AprilTag's id is read from the images.

options:
  --mount M   eye_to_hand or eye_in_hand; default from SRC_DIR's name (eye-to-hand / eye-in-hand)
  --no-copy   refer to the images in SRC_DIR by relative paths instead of copying them
  --force     write into an OUT_DIR that is not empty (files of the same name are replaced)
)";
}

std::string planUsage() {
  return R"(usage: pickcell plan --camera FILE --target FILE --base-T-camera X,Y,Z,ROLL,PITCH,YAW
                     --flange-T-target X,Y,Z,ROLL,PITCH,YAW --reach XMIN,YMIN,ZMIN,XMAX,YMAX,ZMAX
                     [--count N] [--max-tilt-deg D] [--margin-px PX] [--seed S]
                     [--format CONVENTION] [--out FILE]

Plans the flange poses (base_T_flange) to record for an eye-to-hand calibration (camera fixed,
board on the flange) from a rough description of the cell: in every pose the whole board is inside
the image, at least a quarter of the image's smaller side large, facing the camera, with the flange
origin inside the reach box. The poses spread over the whole usable depth range along the camera's
optical axis, tilt about two axes and turn about the board normal, in an order the robot can walk.
Prints one line per pose to paste into a robot program and a summary; exit code 1 when the cell
admits too few poses, with what limits it.

options:
  --camera FILE         camera.yaml (width, height, fx, fy, cx, cy; datasheet values are fine)
  --target FILE         target.yaml (the board)
  --base-T-camera P     the camera's pose in the base frame, roughly: mm and deg, R = Rz Ry Rx
  --flange-T-target P   the board's pose on the flange, roughly
  --reach B             the box the flange origin may reach, base frame, mm
  --count N             number of poses (default 30)
  --max-tilt-deg D      largest angle between the board normal and the optical axis (default 35)
  --margin-px PX        free image border around the board (default 5 % of the smaller side)
  --seed S              another seed gives another plan of the same kind (default 1)
  --format C            pose convention of the list and the CSV: xyz_mm_rpy_deg (default),
                        xyz_m_rotvec_rad, xyz_mm_quat_wxyz, xyz_m_thetau, xyz_m_quat_xyzw
  --out FILE            also write the poses as CSV (header index and the convention's columns),
                        atomically; a plan, not a dataset's poses.csv (it has no image column)
)";
}

}  // namespace pickcell::cli
