"""Board strings and board detection: parsing (good and bad), object points, checkerboards in the
real OpenCV chessboard images (both polarities, canonical corner order, stereo consistency),
ChArUco boards rendered by OpenCV and warped by a known homography, refusals with a reason."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from helpers import shared_path
from hullmocap.calibrate.boards import (
    Board,
    Detection,
    detect,
    detect_explained,
    diagnose,
    parse_board,
    to_gray,
)

CHESS = "checkerboard:9x6:0.025"
CHARUCO = "charuco:7x5:0.04:0.03:DICT_4X4_50"


# ---------------------------------------------------------------- parsing

def test_checkerboard_string_gives_inner_corners_in_opencv_order():
    b = parse_board(CHESS)
    assert (b.kind, b.cols, b.rows, b.square) == ("checkerboard", 9, 6, 0.025)
    assert b.n_corners == 54 and b.grid == (9, 6) and b.object_points.shape == (54, 3)
    assert np.allclose(b.object_points[1], [0.025, 0, 0])      # along a row: x
    assert np.allclose(b.object_points[9], [0, 0.025, 0])      # next row: y
    assert np.allclose(b.object_points[53], [8 * 0.025, 5 * 0.025, 0])
    assert np.array_equal(b.ids, np.arange(54))
    assert parse_board(b.spec) == b and str(b) == CHESS
    assert parse_board(" Checkerboard : 9X6 : 0.025 ") == b
    assert not b.symmetric and parse_board("checkerboard:7x5:0.1").symmetric
    with pytest.raises(ValueError):
        b.object_points[0, 0] = 1.0                             # read-only


def test_charuco_string_matches_opencv_board():
    b = parse_board(CHARUCO)
    assert (b.cols, b.rows, b.square, b.marker, b.dictionary) == (7, 5, 0.04, 0.03, "DICT_4X4_50")
    assert b.n_corners == 24 and b.grid == (6, 4)
    cv_points = b.opencv_board().getChessboardCorners()
    assert np.allclose(b.object_points, cv_points, atol=1e-7)
    assert parse_board(b.spec) == b
    assert parse_board("charuco:7x5:0.04:0.03:dict_4x4_50") == b


@pytest.mark.parametrize("text, fragment", [
    ("", "expected 'checkerboard:COLSxROWS:SQUARE_M'"),
    ("checkerboard:9x6", "takes COLSxROWS and SQUARE_M"),
    ("checkerboard:9x6:0.025:1", "takes COLSxROWS and SQUARE_M"),
    ("chessboard:9x6:0.025", "unknown kind 'chessboard'"),
    ("checkerboard:9by6:0.025", "expected 'checkerboard:COLSxROWS:SQUARE_M'"),
    ("checkerboard:9x6:abc", "SQUARE_M: expected a number of metres, got 'abc'"),
    ("checkerboard:9x6:25", "25 m is implausible; sizes are in metres (25 mm is 0.025)"),
    ("checkerboard:9x6:-0.02", "expected a positive number of metres, got -0.02"),
    ("checkerboard:9x6:0", "expected a positive number of metres"),
    ("checkerboard:2x6:0.02", "at least 3x3 inner corners"),
    ("charuco:7x5:0.04:0.03", "takes COLSxROWS, SQUARE_M, MARKER_M and DICT"),
    ("charuco:7x5:0.04:0.05:DICT_4X4_50", "expected a marker smaller than the square"),
    ("charuco:7x5:0.04:0.03:DICT_9X9_50", "expected an OpenCV ArUco dictionary"),
    ("charuco:12x12:0.04:0.03:DICT_4X4_50", "needs 72 markers but DICT_4X4_50 has 50"),
    ("charuco:1x5:0.04:0.03:DICT_4X4_50", "at least 2x2 squares"),
])
def test_bad_board_strings_say_what_is_expected(text, fragment):
    with pytest.raises(ValueError, match="board") as err:
        parse_board(text)
    assert fragment in str(err.value)


def test_non_string_and_bad_fields():
    with pytest.raises(ValueError, match="expected 'checkerboard"):
        parse_board(None)
    with pytest.raises(ValueError, match="board cols: expected an integer"):
        Board("checkerboard", 9.0, 6, 0.025)
    with pytest.raises(ValueError, match="board kind"):
        Board("circles", 9, 6, 0.025)
    with pytest.raises(ValueError, match="no marker size or dictionary"):
        Board("checkerboard", 9, 6, 0.025, 0.02)


# ---------------------------------------------------------------- real checkerboards

@pytest.fixture(scope="module")
def chess_dir():
    return shared_path("opencv_chessboards")


def _read(folder, name):
    img = cv2.imread(str(folder / name))
    assert img is not None, name
    return img


def _dark_cell_first(gray, corners, board):
    g = corners.reshape(board.rows, board.cols, 2)
    first = g[:2, :2].reshape(-1, 2).mean(0)
    last = g[-2:, -2:].reshape(-1, 2).mean(0)
    at = lambda p: float(gray[int(round(p[1])) - 2:int(round(p[1])) + 3,  # noqa: E731
                              int(round(p[0])) - 2:int(round(p[0])) + 3].mean())
    dx = (g[:, 1:] - g[:, :-1]).mean((0, 1))
    dy = (g[1:] - g[:-1]).mean((0, 1))
    return at(first) < at(last), dx[0] * dy[1] - dx[1] * dy[0] > 0


def test_real_checkerboard_found_in_both_polarities(chess_dir):
    board = parse_board(CHESS)
    img = _read(chess_dir, "left01.jpg")
    det = detect(board, img)
    assert isinstance(det, Detection) and len(det) == 54 and det.image_size == (640, 480)
    assert not det.inverted and det.method == "sb"
    assert 1.5 < det.blur_px < 4.0                       # sharp (OpenCV's estimate: 2.7 px)
    dark, handed = _dark_cell_first(to_gray(img), det.corners, board)
    assert dark and handed
    assert np.array_equal(det.object_points(board), board.object_points)

    inv = detect(board, 255 - img)                       # a board printed the other way round
    assert inv is not None and len(inv) == 54            # (SB finds it without inverting back)
    # same corners; the dark cell is now at the opposite end, so the order turns half round
    assert np.abs(inv.corners[::-1] - det.corners).max() < 0.05
    assert _dark_cell_first(to_gray(255 - img), inv.corners, board) == (True, True)


def test_mirrored_view_keeps_the_board_handedness(chess_dir):
    board = parse_board(CHESS)
    img = cv2.flip(_read(chess_dir, "left03.jpg"), 1)
    det = detect(board, img)
    assert det is not None
    assert _dark_cell_first(to_gray(img), det.corners, board) == (True, True)


def test_corner_order_agrees_between_the_stereo_cameras(chess_dir):
    """Corner k in the left image is corner k in the right one: the pair is side by side, so a
    corner's rows agree within some pixels and its disparity is positive (a turned order would
    put corner 0 at the far end of the board)."""
    board = parse_board(CHESS)
    for k in ("02", "06", "12"):
        left = detect(board, _read(chess_dir, f"left{k}.jpg"))
        right = detect(board, _read(chess_dir, f"right{k}.jpg"))
        du = left.corners[:, 0] - right.corners[:, 0]
        dv = left.corners[:, 1] - right.corners[:, 1]
        assert np.abs(dv).max() < 30 and 60 < du.min() and du.max() < 250, k


def test_blurred_board_is_refused_with_a_reason(chess_dir):
    board = parse_board(CHESS)
    img = cv2.GaussianBlur(_read(chess_dir, "left01.jpg"), (0, 0), 3.0)
    det, why = detect_explained(board, img)
    assert det is None and why.startswith("blurred: edges") and "limit 6 px" in why
    kernel = np.zeros((21, 21), np.float32)
    kernel[10, :] = 1 / 21                               # horizontal motion blur
    det, why = detect_explained(board, cv2.filter2D(_read(chess_dir, "left01.jpg"), -1, kernel))
    assert det is None and why.startswith("blurred")
    assert detect(board, img, max_blur_px=np.inf) is not None


def test_no_board_and_bad_images():
    board = parse_board(CHESS)
    noise = np.random.default_rng(0).integers(0, 256, (120, 160), dtype=np.uint8)
    assert detect_explained(board, noise) == (None, "no board found")
    with pytest.raises(ValueError, match="image: expected a uint8 image, got dtype float64"):
        detect(board, noise.astype(float))
    with pytest.raises(ValueError, match=r"image: expected shape \(H, W\) or \(H, W, 3\)"):
        detect(board, np.zeros((50, 50, 2), np.uint8))
    with pytest.raises(ValueError, match="expected an image array"):
        detect(board, "left01.jpg")
    with pytest.raises(ValueError, match="board: expected a Board"):
        detect(CHESS, noise)


def test_diagnose_squares_counted_instead_of_corners(chess_dir):
    img = _read(chess_dir, "left01.jpg")
    hint = diagnose(parse_board("checkerboard:10x7:0.025"), img)
    assert "checkerboard:9x6" in hint and "inner corners" in hint
    assert "checkerboard:9x6" in diagnose(parse_board("checkerboard:8x5:0.025"), img)


# ---------------------------------------------------------------- synthetic ChArUco

PPM = 2000.0   # pixels per metre of the flat rendering


def _charuco_scene(board: Board, legacy: bool = False):
    """The board rendered by OpenCV (flat, PPM px/m), warped by a known homography into an
    800x600 image; returns the image and the true pixel positions of all corners."""
    w, h = int(round(board.cols * board.square * PPM)), int(round(board.rows * board.square * PPM))
    flat = board.opencv_board(legacy=legacy).generateImage((w, h), marginSize=0, borderBits=1)
    src = np.float32([[0, 0], [w, 0], [w, h], [0, h]])
    dst = np.float32([[150, 120], [620, 90], [700, 480], [110, 520]])
    H = cv2.getPerspectiveTransform(src, dst)
    img = cv2.warpPerspective(flat, H, (800, 600), flags=cv2.INTER_AREA, borderValue=255)
    # board point (x, y) metres lies at flat pixel-centre coordinates x * PPM - 0.5
    flat_xy = board.object_points[:, :2] * PPM - 0.5
    truth = cv2.perspectiveTransform(flat_xy.reshape(-1, 1, 2), H).reshape(-1, 2)
    return cv2.cvtColor(img, cv2.COLOR_GRAY2BGR), truth


def test_charuco_detected_with_the_right_ids():
    board = parse_board(CHARUCO)
    img, truth = _charuco_scene(board)
    det = detect(board, img)
    assert det is not None and det.method == "charuco" and not det.inverted
    assert np.array_equal(det.ids, np.arange(24))
    assert np.abs(det.corners - truth[det.ids]).max() < 0.3
    inv = detect(board, 255 - img)
    assert inv is not None and inv.inverted and np.array_equal(inv.ids, np.arange(24))
    assert np.abs(inv.corners - truth[inv.ids]).max() < 0.3


def test_charuco_partial_and_blurred_views_are_refused():
    board = parse_board(CHARUCO)
    img, truth = _charuco_scene(board)
    crop = img.copy()
    crop[:, 300:] = 255                                   # only the left part of the board
    det, why = detect_explained(board, crop)
    assert det is None and why.startswith("partial board:") and "of 24 ChArUco corners" in why
    det, why = detect_explained(board, crop, min_corners=3)
    assert det is None and why == "partial board: the 4 ChArUco corners found lie on one line"
    crop[:, 300:400] = img[:, 300:400]
    det = detect(board, crop)
    assert det is not None and np.array_equal(det.ids, [0, 1, 6, 7, 12, 13, 18, 19])
    assert np.abs(det.corners - truth[det.ids]).max() < 0.3
    det, why = detect_explained(board, cv2.GaussianBlur(img, (0, 0), 3.0))
    assert det is None and why.startswith(("blurred", "partial")), why


def test_charuco_legacy_layout_and_wrong_strings():
    board = parse_board("charuco:5x6:0.04:0.03:DICT_4X4_50")          # even rows: layouts differ
    img, truth = _charuco_scene(board, legacy=True)
    det = detect(board, img)
    assert det is not None and det.method == "charuco-legacy"
    assert np.abs(det.corners - truth[det.ids]).max() < 0.3
    img, _ = _charuco_scene(parse_board(CHARUCO))
    assert "DICT_4X4_50" in diagnose(parse_board("charuco:7x5:0.04:0.03:DICT_5X5_100"), img)
    assert "swapped" in diagnose(parse_board("charuco:5x7:0.04:0.03:DICT_4X4_50"), img)
    assert "ChArUco board?" in diagnose(parse_board(CHESS), img)
