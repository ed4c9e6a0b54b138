// The command lines of the pickcell tool and their --help texts (io/command_line.hpp lays them
// out). README.md, "pickcell calibrate" and the sections after it, say the same at length.
#include "cli/commands.hpp"

namespace pickcell::cli {
namespace {

using io::CommandSpec;

io::HelpEntry usageOrInputError() {
  return {"2", "usage or input error (the message names the option, file, line or key)"};
}

}  // namespace

const CommandSpec& mainSpec() {
  static const CommandSpec spec{
      "pickcell",
      {"COMMAND [ARG]...", "help [COMMAND]"},
      "Camera-to-robot calibration for a vision-guided picking cell: calibrate a camera\n"
      "and a robot from a dataset of images and recorded poses, check a calibration,\n"
      "plan the poses to record, and print the register map for the PLC.\n",
      {{"calibrate DATASET", "calibrate camera and robot from a dataset directory"},
       {"verify DATASET", "check a calibration on samples it was not computed from"},
       {"detect DATASET", "export the detected points and each view's camera_T_target"},
       {"import-visp SRC OUT", "convert ViSP's hand-eye example data into a dataset directory"},
       {"plan", "plan the robot poses to record for an eye-to-hand calibration"},
       {"registers", "print the Modbus register map and result codes for the PLC"},
       {"records DIR", "list the cycle records pickcelld kept in its state directory"},
       {"replay --config FILE", "run the recorded images again through the configuration now"},
       {"status", "print what a running pickcelld reports (state, counts, cycle times)"},
       {"help [COMMAND]", "print this help, or the help of COMMAND"}},
      {},
      "Run 'pickcell COMMAND --help' for the options of a command; every command takes\n"
      "--help and --version.\n",
      {{"0", "success"},
       {"1", "no result: calibration, check or plan failed, or a limit was exceeded"},
       usageOrInputError()}};
  return spec;
}

const CommandSpec& calibrateSpec() {
  static const CommandSpec spec{
      "pickcell calibrate",
      {"DATASET [OPTION]..."},
      "Detects the target in every image of DATASET (target.yaml, poses.csv, optional\n"
      "camera.yaml and dataset.yaml), solves for the camera and target poses by least\n"
      "squares on pixel reprojection error, and writes the calibration file.\n",
      {},
      {{"out", "FILE",
        "calibration file to write (default DATASET/calibration.yaml); written atomically: on "
        "any error no file is created or replaced"},
       {"intrinsics", "MODE",
        "fixed: use camera.yaml as is; refine: start from camera.yaml and refine; estimate: "
        "estimate from the same images. Default: fixed if camera.yaml says calibrated: true, "
        "refine if calibrated: false, estimate without camera.yaml"},
       {"json", "", "print the result as JSON on stdout instead of the summary table"},
       {"report", "DIR",
        "also write the calibration report to DIR: index.html with the figures (per-sample "
        "errors, residuals over the image, pose coverage, predicted pick error, verdict) and "
        "the worst samples as PNG overlays; DIR must be new, empty or an earlier report, and "
        "is replaced as a whole"},
       {"quiet", "",
        "print only warnings, errors and a one-line result: no notes, no progress line, no "
        "summary table (with --json: the JSON only)"}},
      "The detections are kept in FILE's name with .detections.json (default\n"
      "DATASET/calibration.detections.json); verify, detect and later runs reuse an\n"
      "image's detection while its bytes, target.yaml and the pickcell build are\n"
      "unchanged, and say how many they reused.\n",
      {{"0", "calibrated, the file written"},
       {"1", "no result: too few usable images, or the solver failed (the message says why)"},
       usageOrInputError()}};
  return spec;
}

const CommandSpec& verifySpec() {
  static const CommandSpec spec{
      "pickcell verify",
      {"DATASET --calibration FILE [OPTION]...", "DATASET --leave-one-out [OPTION]..."},
      "Accuracy check: from each image, predict the flange pose through the calibration\n"
      "(base_T_camera * camera_T_target * inverse(flange_T_target), or the eye-in-hand\n"
      "chain) and compare it with the pose recorded in poses.csv. Prints per sample,\n"
      "and as max |error| and RMS over the samples: dx, dy, dz (mm), droll, dpitch,\n"
      "dyaw (deg), the position error (mm) and the rotation angle (deg).\n",
      {},
      {{"calibration", "FILE",
        "the calibration file to check; DATASET should hold samples that were not used to "
        "compute it"},
       {"leave-one-out", "",
        "calibrate without sample k and check on sample k, for every k (for small sets)"},
       {"intrinsics", "MODE", "with --leave-one-out: fixed, refine or estimate, as for calibrate"},
       {"max-position-mm", "X",
        "exit 1 when the max |error| of the position (the largest distance between predicted "
        "and recorded flange origin over the samples) exceeds X mm"},
       {"max-rotation-deg", "Y",
        "exit 1 when the max |error| of the rotation angle (the largest over the samples) "
        "exceeds Y deg"},
       {"json", "",
        "print {\"samples\", \"skipped\", \"max_abs\", \"rms\", ...} as JSON on stdout; with a "
        "limit also \"limits\": {\"max_position_mm\", \"max_rotation_deg\", \"passed\"}"}},
      "The limits gate on the max |error| row of the output, the one an acceptance test\n"
      "quotes: every checked sample must be within them.\n",
      {{"0", "checked, and within the limits given"},
       {"1", "no sample could be checked, or a limit was exceeded (the message names it)"},
       usageOrInputError()}};
  return spec;
}

const CommandSpec& detectSpec() {
  static const CommandSpec spec{
      "pickcell detect",
      {"DATASET [--json]"},
      "Detects the target in every image of DATASET (or reuses\n"
      "DATASET/calibration.detections.json, see calibrate) and, with camera.yaml,\n"
      "solves each view's camera_T_target by PnP (without camera.yaml: the points\n"
      "only). Prints one line per image: found or why not, the number of points, the\n"
      "PnP RMS.\n",
      {},
      {{"json", "",
        "{format: \"pickcell-detect-1\", dataset, camera, intrinsics: \"calibrated\" or "
        "\"nominal\" (camera.yaml's calibrated: false; camera_T_target is then approximate) or "
        "null, found, total, images: [{image, "
        "found, failure, image_points: [[u, v], ...] (px), object_indices, object_points_mm: "
        "[[x, y, z], ...] (target frame), camera_T_target: 4x4 rows (mm) or null, rms_px}]}"}},
      {},
      {{"0", "the target was found in at least one image"},
       {"1", "the target was found in no image"},
       usageOrInputError()}};
  return spec;
}

const CommandSpec& importVispSpec() {
  static const CommandSpec spec{
      "pickcell import-visp",
      {"SRC_DIR OUT_DIR [OPTION]..."},
      "Converts ViSP's hand-eye calibration data (franka_pose_rPe_N.yaml,\n"
      "franka_image-N.png, franka_camera.xml, apriltag-data.txt or chessboard-data.txt)\n"
      "into a pickcell dataset directory: poses.csv in pose_format xyz_m_thetau,\n"
      "camera.yaml (calibrated: true), target.yaml, dataset.yaml. An AprilTag's id is\n"
      "read from the images.\n",
      {},
      {{"mount", "M",
        "eye_to_hand or eye_in_hand; default from SRC_DIR's name (eye-to-hand or eye-in-hand)"},
       {"no-copy", "", "refer to the images in SRC_DIR by relative paths instead of copying them"},
       {"force", "",
        "write into an OUT_DIR that is not empty (files of the same name are replaced)"}},
      {},
      {{"0", "the dataset was written"}, usageOrInputError()}};
  return spec;
}

const CommandSpec& planSpec() {
  static const CommandSpec spec{
      "pickcell plan",
      {"--camera FILE --target FILE --base-T-camera P --flange-T-target P --reach B "
       "[OPTION]..."},
      "Plans the flange poses (base_T_flange) to record for an eye-to-hand calibration\n"
      "(camera fixed, board on the flange) from a rough description of the cell: in\n"
      "every pose the whole board is inside the image, at least a quarter of the\n"
      "image's smaller side large, facing the camera, with the flange origin inside the\n"
      "reach box. The poses spread over the whole usable depth range along the camera's\n"
      "optical axis, tilt about two axes and turn about the board normal, in an order\n"
      "the robot can walk. Prints one line per pose to paste into a robot program, and\n"
      "a summary.\n",
      {},
      {{"camera", "FILE", "camera.yaml (width, height, fx, fy, cx, cy; datasheet values are fine)"},
       {"target", "FILE", "target.yaml (the board)"},
       {"base-T-camera", "P",
        "the camera's pose in the base frame, roughly: X,Y,Z,ROLL,PITCH,YAW in mm and deg, "
        "R = Rz Ry Rx"},
       {"flange-T-target", "P",
        "the board's pose on the flange, roughly: X,Y,Z,ROLL,PITCH,YAW as above"},
       {"reach", "B",
        "the box the flange origin may reach: XMIN,YMIN,ZMIN,XMAX,YMAX,ZMAX (base frame, mm)"},
       {"count", "N", "number of poses (default 30)"},
       {"max-tilt-deg", "D",
        "largest angle between the board normal and the optical axis (default 35)"},
       {"margin-px", "PX", "free image border around the board (default 5 % of the smaller side)"},
       {"seed", "S", "another seed gives another plan of the same kind (default 1)"},
       {"format", "C",
        "pose convention of the list and the CSV, any of a dataset's pose_format: "
        "xyz_mm_rpy_deg (default), xyz_m_rotvec_rad, xyz_mm_quat_wxyz, xyz_m_thetau, "
        "xyz_m_quat_xyzw, matrix (16 numbers m00..m33 per pose, row-major, mm), matrix_m (the "
        "same in m)"},
       {"out", "FILE",
        "also write the poses as CSV (header index and the convention's columns), atomically; "
        "a plan, not a dataset's poses.csv (it has no image column)"}},
      {},
      {{"0", "planned"},
       {"1", "the cell admits too few poses (the message says what limits it)"},
       usageOrInputError()}};
  return spec;
}

const CommandSpec& registersSpec() {
  static const CommandSpec spec{
      "pickcell registers",
      {"[--format csv|md] [--config FILE]"},
      "Prints the Modbus register map between the PLC and pickcelld (name, address,\n"
      "count, type, access, unit, description) followed by the result codes, the\n"
      "command codes and the calibration verdicts. Addresses are 0-based holding\n"
      "registers (4xxxx notation: add 40001).\n",
      {},
      {{"format", "F", "csv (default) or md (a Markdown table)"},
       {"config", "FILE",
        "a pickcelld configuration: print the map with its modbus.value_encoding, "
        "float_word_order and pose_convention (default: float32, ABCD, xyz_mm_rpy_deg)"}},
      {},
      {{"0", "printed"}, usageOrInputError()}};
  return spec;
}

}  // namespace pickcell::cli
