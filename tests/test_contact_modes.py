"""Two-stage contact-mode selection (Eq. 12-14) and the TCP reference, against hand computations.

Common numbers for the 0.6 x 0.6 m box used below (pose at the origin unless stated):
* c = mean distance of a uniform 0.6 m square from its centre = 0.6 * 0.38260 = 0.22956 m, c^2 = 0.05270.
* back face: n = (1, 0); anchors r_L = (-0.3, +0.18), r_C = (-0.3, 0), r_R = (-0.3, -0.18)
  (0.18 = ANCHOR_FRACTION 0.6 * half face 0.3; the pusher at the back looks along +x, its left is +y).
* (r x n)_z = r_x n_y - r_y n_x = -r_y: L -> -0.18, R -> +0.18.
* kappa_L = kappa_R = 1 / (c^2 + 0.09 + 0.0324) = 1 / 0.17510 = 5.711.
* s = 0.05: dtheta_L = 0.05 * 5.711 * (-0.18) = -0.0514 rad, dtheta_R = +0.0514 rad, dtheta_C = 0.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from namo_bt.contact import (
    STAGE_FAR,
    STAGE_NEAR,
    ContactMode,
    ModeSelectionParams,
    anchor_world,
    kappa,
    mode_changed,
    needs_switch,
    nominal_effect,
    select_mode,
    tcp_reference,
)
from namo_bt.geometry import Pose2
from namo_bt.robot_model import ROBOT

SIZE = (0.6, 0.6, 0.5)
ORIGIN = Pose2(0.0, 0.0, 0.0)
PARAMS = ModeSelectionParams()  # d_s 0.5, eps_s 8 deg, s 0.05, unit weights


def test_hand_numbers_of_the_nominal_effect():
    assert kappa(SIZE, ContactMode("back", "L")) == pytest.approx(5.711, abs=2e-3)
    dp, dth = nominal_effect(SIZE, ContactMode("back", "L"), 0.05)
    assert np.allclose(dp, [0.05, 0.0])
    assert dth == pytest.approx(-0.0514, abs=2e-4)
    assert nominal_effect(SIZE, ContactMode("back", "R"), 0.05)[1] == pytest.approx(0.0514, abs=2e-4)


def test_straight_push_uses_the_back_centre_in_stage_one():
    # e = (2, 0): back face (n.e/|e| = 1), eps_d = 0 <= eps_s: position term only. Every anchor has
    # dp = (0.05, 0), cost |(1.95, 0)|^2 = 3.8025 for all three: the tie goes to the centre.
    d = select_mode(ORIGIN, SIZE, Pose2(2.0, 0.0, 0.0), params=PARAMS)
    assert d.mode == ContactMode("back", "C")
    assert d.stage == STAGE_FAR
    assert d.eps_d == pytest.approx(0.0)
    assert dict(d.costs)["C"] == pytest.approx(3.8025)
    assert dict(d.costs)["L"] == pytest.approx(3.8025)


def test_large_direction_error_aligns_with_an_off_centre_anchor():
    # e = (1.5, 1.2), |e| = 1.921 > d_s. Eq. 12: back 1.5/1.921 = 0.781 beats right (-y face,
    # n = (0, 1)) 1.2/1.921 = 0.625. eps_d = atan2(1.2, 1.5) = 0.6747 rad (38.7 deg) > 8 deg, so the
    # orientation term alone with dtheta_ref = eps_d: C 0.6747^2 = 0.4552, R (0.6747 - 0.0514)^2 = 0.3885,
    # L (0.6747 + 0.0514)^2 = 0.5273 -> R: pushing the -y rear corner turns the box CCW toward the target.
    d = select_mode(ORIGIN, SIZE, Pose2(1.5, 1.2, 0.0), params=PARAMS)
    assert d.stage == STAGE_FAR
    assert d.face == "back"
    assert d.mode.anchor == "R"
    assert d.eps_d == pytest.approx(math.atan2(1.2, 1.5))
    costs = dict(d.costs)
    assert costs["C"] == pytest.approx(0.4552, abs=1e-3)
    assert costs["R"] == pytest.approx(0.3885, abs=1e-3)
    assert costs["L"] == pytest.approx(0.5273, abs=1e-3)
    # Mirror image: the target to the right needs the clockwise-turning L anchor.
    assert select_mode(ORIGIN, SIZE, Pose2(1.5, -1.2, 0.0), params=PARAMS).mode == ContactMode("back", "L")


def test_small_direction_error_still_pushes_straight():
    # eps_d = atan2(0.1, 2) = 2.9 deg <= 8 deg -> position term only -> centre.
    assert select_mode(ORIGIN, SIZE, Pose2(2.0, 0.1, 0.0), params=PARAMS).mode == ContactMode("back", "C")


@pytest.mark.parametrize(("yaw_error", "anchor"), [(0.3, "R"), (-0.3, "L"), (0.0, "C")])
def test_stage_two_picks_the_anchor_whose_rotation_sign_matches(yaw_error, anchor):
    # e = (0.3, 0), |e| <= d_s: stage 2. Position term equal for every anchor (0.25^2 = 0.0625).
    # yaw error +0.3: C 0.09, R (0.3 - 0.0514)^2 = 0.0618, L (0.3514)^2 = 0.1235 -> R (CCW);
    # -0.3 mirrors to L; 0 -> C (0 against 0.0514^2).
    d = select_mode(ORIGIN, SIZE, Pose2(0.3, 0.0, yaw_error), params=PARAMS)
    assert d.stage == STAGE_NEAR
    assert d.mode == ContactMode("back", anchor)
    if yaw_error > 0:
        assert dict(d.costs)["R"] == pytest.approx(0.0625 + 0.0618, abs=1e-3)


def test_negligible_translation_keeps_the_current_face_for_orientation():
    # e = (0.01, 0) < 0.05 (negligible): Eq. 12 alone would say back, but the current face (left, +y, n = (0, -1))
    # is retained. The pusher at the left face looks along -y, its left is +x: r_L = (0.18, 0.3),
    # (r x n)_z = 0.18 * -1 = -0.18 (CW); r_R = (-0.18, 0.3) -> +0.18 (CCW). Yaw error +0.3 -> R.
    d = select_mode(ORIGIN, SIZE, Pose2(0.01, 0.0, 0.3), current_face="left", params=PARAMS)
    assert d.orientation_only
    assert d.mode == ContactMode("left", "R")
    assert not needs_switch(ORIGIN, SIZE, Pose2(0.01, 0.0, 0.3), "left", PARAMS)
    # Without a current face the fallback of Eq. 12 is used.
    assert select_mode(ORIGIN, SIZE, Pose2(0.01, 0.0, 0.3), params=PARAMS).face == "back"


def test_reached_target_reports_stage_zero():
    d = select_mode(ORIGIN, SIZE, Pose2(0.02, 0.01, math.radians(2.0)), current_face="back", params=PARAMS)
    assert d.reached and d.stage == 0


def test_switch_predicate_with_hysteresis():
    # Target straight to +y: e = (0, 2), best face right (-y face, n = (0, 1)); back is 90 deg off -> switch.
    assert needs_switch(ORIGIN, SIZE, Pose2(0.0, 2.0, 0.0), "back", PARAMS)
    assert select_mode(ORIGIN, SIZE, Pose2(0.0, 2.0, 0.0), "back", PARAMS).face == "right"
    # e = (1.0, 1.1): Eq. 12 prefers right (1.1/1.487 = 0.740 vs 0.673) but back is only
    # atan2(1.1, 1.0) = 47.7 deg off, within 45 + 10 deg hysteresis -> keep back, no switch.
    assert not needs_switch(ORIGIN, SIZE, Pose2(1.0, 1.1, 0.0), "back", PARAMS)
    assert needs_switch(ORIGIN, SIZE, Pose2(1.0, 1.1, 0.0), "front", PARAMS)


def test_selection_follows_the_box_frame():
    # Box turned +90 deg: the world target (0, 2) is (2, 0) in the object frame -> back/C.
    box = Pose2(0.0, 0.0, math.pi / 2)
    d = select_mode(box, SIZE, Pose2(0.0, 2.0, math.pi / 2), params=PARAMS)
    assert d.mode == ContactMode("back", "C")
    assert d.error_object == pytest.approx((2.0, 0.0), abs=1e-9)


def test_tcp_reference_on_the_anchor():
    # Box at (1, 2), yaw 0: back/C face point (-0.3, 0). Default penetration 0.01 = half the 0.02 pad,
    # so the pad centre sits exactly on the face: (0.7, 2.0, push height).
    box = Pose2(1.0, 2.0, 0.0)
    p = tcp_reference(box, SIZE, ContactMode("back", "C"))
    assert np.allclose(p, [0.7, 2.0, ROBOT.push_tcp_height])
    # Pre-contact 5 cm out: centre at -0.3 - 0.05 - 0.01 = -0.36 -> x = 0.64.
    p = tcp_reference(box, SIZE, ContactMode("back", "C"), height=0.3, penetration=-0.05)
    assert np.allclose(p, [0.64, 2.0, 0.3])
    # Box turned +90 deg at (1, 2): back/L anchor r = (-0.3, 0.18) rotates to (-0.18, -0.3) -> (0.82, 1.7).
    box = Pose2(1.0, 2.0, math.pi / 2)
    p = tcp_reference(box, SIZE, ContactMode("back", "L"))
    assert np.allclose(p[:2], [0.82, 1.7])
    assert np.allclose(p[:2], anchor_world(box, SIZE, ContactMode("back", "L")))


def test_bad_effect_model_is_rejected():
    with pytest.raises(ValueError):
        ModeSelectionParams(effect="magic")


def test_sticking_effect_model_is_consistent():
    # With the lateral drift included the same hand case still turns the box with the R anchor.
    params = ModeSelectionParams(effect="sticking")
    assert select_mode(ORIGIN, SIZE, Pose2(0.3, 0.0, 0.3), params=params).mode == ContactMode("back", "R")


def test_anchor_hysteresis_band():
    # Stage 2 at e = (0.3, 0), R cost (ref - 0.0514)^2 vs C cost ref^2 (position terms equal).
    # Without a current anchor the boundary is ref = 0.0257. With margin 0.002 and current R, C only wins
    # below ref = (0.0514^2 - 0.002) / (2 * 0.0514) = 0.0062; with current C, R only above
    # (0.0514^2 + 0.002) / (2 * 0.0514) = 0.0452.
    def pick(yaw: float, current: str | None) -> str:
        return select_mode(ORIGIN, SIZE, Pose2(0.3, 0.0, yaw), "back", PARAMS, current_anchor=current).mode.anchor

    assert pick(0.03, None) == "R" and pick(0.02, None) == "C"
    assert pick(0.01, "R") == "R" and pick(0.004, "R") == "C"
    assert pick(0.04, "C") == "C" and pick(0.05, "C") == "R"
    # Aligned stage-1 pushing ignores the current anchor: straight pushes go back to the centre.
    assert select_mode(ORIGIN, SIZE, Pose2(2.0, 0.0, 0.0), "back", PARAMS, current_anchor="R").mode.anchor == "C"


def test_mode_change_kind():
    d = select_mode(ORIGIN, SIZE, Pose2(1.5, 1.2, 0.0), params=PARAMS)    # back/R
    assert mode_changed(d, ContactMode("back", "R")) == "none"
    assert mode_changed(d, ContactMode("back", "C")) == "slide"
    assert mode_changed(d, ContactMode("left", "R")) == "switch"
    assert mode_changed(d, None) == "switch"
