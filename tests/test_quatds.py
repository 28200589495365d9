"""QuatDS against closed forms (a geodesic-decay system), brute force, and pos_ori data."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from scipy.stats import multivariate_normal

from seds_drake.core import quaternion as Q
from seds_drake.data import Demonstration
from seds_drake.ds.quatds import QuatDS

LAMBDA = 1.0  # decay rate of the synthetic system, 1/s
DT = 0.01


def _decay_demos(n=6, seed=0, att=None):
    """Trajectories q(t) = att o exp(e^{-lambda t} u0), geodesics into att.

    Their body angular velocity is omega = -lambda rotvec(att* q).
    """
    rng = np.random.default_rng(seed)
    att = Q.random_unit_quaternions(1, rng)[0] if att is None else att
    t = np.arange(0, 12.0, DT)  # ends within 2e-5 rad of att
    demos = []
    for _ in range(n):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        angle = rng.uniform(0.6, 2.5)  # rotation angle at the start, rad
        rv = np.exp(-LAMBDA * t)[:, None] * angle * axis
        demos.append((t, Q.multiply(att, Q.from_rotation_vector(rv))))
    return att, demos


@pytest.fixture(scope="module")
def decay_model():
    att, demos = _decay_demos()
    return att, demos, QuatDS(n_components=3).fit(demos)


def test_recovers_the_closed_form_system(decay_model):
    att, demos, model = decay_model
    assert Q.rotation_angle(model.attractor_, att) < 1e-4
    assert model.dt_ == pytest.approx(DT)
    # labels are one-sample differences: x+ = exp(-lambda dt) x, hence this A (and omega)
    rate = (np.exp(-LAMBDA * DT) - 1.0) / DT
    far = np.argmax(Q.geodesic_distance(model.means_, att))
    np.testing.assert_allclose(model.A_[far], rate * np.eye(3), atol=1e-4)
    # components near the attractor see only small x and tiny steps: looser
    for a in model.A_:
        np.testing.assert_allclose(a, rate * np.eye(3), atol=1e-2)
    q = np.vstack([d[1][::50] for d in demos])
    expected = rate * Q.to_rotation_vector(Q.body_difference(att, q))
    np.testing.assert_allclose(model.angular_velocity(q), expected, atol=2e-4)
    # world frame: R(q) omega_body, checked with scipy (scalar last)
    r = Rotation.from_quat(q[:, [1, 2, 3, 0]])
    np.testing.assert_allclose(
        model.angular_velocity(q, frame="world"), r.apply(expected), atol=2e-4
    )


def test_algorithm1_step_equals_exp_of_transported_output(decay_model):
    _, demos, model = decay_model
    q = Q.random_unit_quaternions(20, 3)
    q = Q.align_hemisphere(q, model.attractor_)
    v = model.predict_tangent(q)
    np.testing.assert_allclose(np.sum(v * model.attractor_, axis=1), 0.0, atol=1e-12)
    q_des = Q.exp_map(q, Q.parallel_transport(np.broadcast_to(model.attractor_, q.shape), q, v))
    stepped = model.rollout(q, model.dt_, 1)[:, 1]
    np.testing.assert_allclose(np.abs(np.sum(stepped * q_des, axis=1)), 1.0, atol=1e-12)


def test_posteriors_match_scipy_gaussians(decay_model):
    _, _, model = decay_model
    q = Q.random_unit_quaternions(30, 5)
    got = model.posteriors(q)
    dens = np.empty_like(got)
    for k, (mu, cov, pi) in enumerate(
        zip(model.means_, model.covariances_, model.priors_, strict=True)
    ):
        u = Q.tangent_to_body(mu, Q.log_map(mu, Q.align_hemisphere(q, mu)))
        dens[:, k] = pi * multivariate_normal(np.zeros(3), cov).pdf(u)
    np.testing.assert_allclose(got, dens / dens.sum(axis=1, keepdims=True), atol=1e-9)
    np.testing.assert_allclose(got.sum(axis=1), 1.0)


def test_double_cover_and_shapes(decay_model):
    _, _, model = decay_model
    q = Q.random_unit_quaternions(10, 8)
    np.testing.assert_allclose(model.angular_velocity(q), model.angular_velocity(-q), atol=1e-12)
    assert model.angular_velocity(q[0]).shape == (3,)
    assert model.rollout(q[0], 0.01, 5).shape == (6, 4)
    assert model.rollout(q, 0.01, 5).shape == (10, 6, 4)
    np.testing.assert_allclose(model.rollout(q[0], 0.01, 5)[0], q[0])


def test_lyapunov_contracts_along_1000_random_rollouts(decay_model):
    _, _, model = decay_model
    q0 = Q.random_unit_quaternions(1000, 11)
    traj = model.rollout(q0, model.dt_, 200)
    v = model.lyapunov(traj.reshape(-1, 4)).reshape(1000, 201)
    rho = 1.0 - model.min_rate * model.dt_
    assert np.all(v[:, 1:] <= rho**2 * v[:, :-1] + 1e-12)
    assert model.contraction_ < 1.0


def test_arbitrary_goal_without_retraining(decay_model):
    _, _, model = decay_model
    rng = np.random.default_rng(4)
    goal = Q.random_unit_quaternions(1, rng)[0]
    q0 = Q.random_unit_quaternions(50, rng)
    traj = model.rollout(q0, model.dt_, 1500, target=goal)
    assert np.degrees(Q.rotation_angle(traj[:, -1], goal)).max() < 1.0
    v = model.lyapunov(traj.reshape(-1, 4), target=goal).reshape(50, -1)
    assert np.all(np.diff(v, axis=1) <= 1e-12)
    # the motion relative to the goal equals the motion relative to the attractor
    shift = Q.multiply(model.attractor_, Q.conjugate(goal))
    ref = model.rollout(Q.multiply(shift, q0), model.dt_, 1500)
    rel = Q.body_difference(goal, traj)
    rel_ref = Q.body_difference(model.attractor_, ref)
    np.testing.assert_allclose(np.abs(np.sum(rel * rel_ref, axis=-1)), 1.0, atol=1e-9)
    # body-frame velocity is what the attractor model gives at the shifted orientation
    np.testing.assert_allclose(
        model.angular_velocity(q0, target=goal),
        model.angular_velocity(Q.multiply(shift, q0)),
        atol=1e-10,
    )
    tv = model.predict_tangent(q0, target=goal)
    np.testing.assert_allclose(np.sum(tv * goal, axis=1), 0.0, atol=1e-12)


def test_save_load_round_trip(decay_model, tmp_path):
    _, _, model = decay_model
    path = model.save(tmp_path / "quat.npz")
    loaded = QuatDS.load(path)
    q = Q.random_unit_quaternions(20, 9)
    np.testing.assert_allclose(
        loaded.angular_velocity(q, frame="world"), model.angular_velocity(q, frame="world")
    )
    np.testing.assert_allclose(loaded.attractor_, model.attractor_)


def test_load_rejects_unstable_or_foreign_files(decay_model, tmp_path):
    from seds_drake.core.model_io import save_model

    _, _, model = decay_model
    base = {
        "attractor": model.attractor_,
        "priors": model.priors_,
        "means": model.means_,
        "covariances": model.covariances_,
        "A": model.A_,
        "dt": np.array(model.dt_),
    }
    bad = dict(base, A=-model.A_)
    save_model(tmp_path / "unstable.npz", "QuatDS", 1, bad)
    with pytest.raises(ValueError, match="not contracting"):
        QuatDS.load(tmp_path / "unstable.npz")
    save_model(tmp_path / "nonunit.npz", "QuatDS", 1, dict(base, attractor=2 * model.attractor_))
    with pytest.raises(ValueError, match="unit"):
        QuatDS.load(tmp_path / "nonunit.npz")
    save_model(tmp_path / "other.npz", "SEDS", 1, base)
    with pytest.raises(ValueError, match="SEDS"):
        QuatDS.load(tmp_path / "other.npz")
    save_model(tmp_path / "shape.npz", "QuatDS", 1, dict(base, A=model.A_[:1]))
    with pytest.raises(ValueError, match="shape"):
        QuatDS.load(tmp_path / "shape.npz")


def test_require_stable_names_the_component(decay_model, tmp_path):
    _, _, model = decay_model
    assert model.require_stable() is model
    bad = QuatDS.load(model.save(tmp_path / "copy.npz"))
    bad.A_ = bad.A_.copy()
    bad.A_[1] = -bad.A_[1]
    bad._prepare()
    norm = np.linalg.norm(np.eye(3) + bad.dt_ * bad.A_[1], 2)
    with pytest.raises(ValueError, match=rf"\|\|I \+ dt_ A_\[1\]\|\|_2 = {norm:.4g} >= 1"):
        bad.require_stable()
    with pytest.raises(ValueError, match="not fitted"):
        QuatDS().require_stable()


def _model_file(model, path, meta):
    from seds_drake.core.model_io import save_model

    arrays = {
        "attractor": model.attractor_,
        "priors": model.priors_,
        "means": model.means_,
        "covariances": model.covariances_,
        "A": model.A_,
        "dt": np.array(model.dt_),
    }
    return save_model(path, "QuatDS", 1, arrays, meta)


def test_load_checks_metadata_and_hyperparameters(decay_model, tmp_path):
    import json
    import zipfile

    _, _, model = decay_model
    path = model.save(tmp_path / "good.npz")
    # __meta__ = null: a bad file, not an AttributeError
    with zipfile.ZipFile(path) as zf:
        members = {name: zf.read(name) for name in zf.namelist()}
    null = tmp_path / "null_meta.npy"
    np.save(null, np.array("null"))
    members["__meta__.npy"] = null.read_bytes()
    with zipfile.ZipFile(tmp_path / "null.npz", "w") as zf:
        for name, data in members.items():
            zf.writestr(name, data)
    with pytest.raises(ValueError, match="metadata must be a JSON object, got null"):
        QuatDS.load(tmp_path / "null.npz")
    meta = json.loads(str(np.load(path)["__meta__"]))
    for key, value, message in (
        ("n_components", "four", "n_components must be an integer"),
        ("n_components", 0, "n_components must be >= 1"),
        ("random_state", 1.5, "random_state must be an integer"),
        ("dt", -0.01, "dt must be > 0"),
        ("min_rate", None, "min_rate must be a real number"),
        ("reg_covar", -1.0, "reg_covar must be >= 0"),
        ("max_step_deg", 200.0, "max_step_deg must be <= 180"),
        ("ridge", "small", "ridge must be a real number"),
    ):
        bad = _model_file(model, tmp_path / "bad.npz", dict(meta, **{key: value}))
        with pytest.raises(ValueError, match=rf"bad\.npz: metadata is invalid: {message}"):
            QuatDS.load(bad)
    # complex arrays are rejected, not cast
    from seds_drake.core.model_io import save_model

    arrays = {"attractor": model.attractor_ + 0j, "priors": model.priors_, "means": model.means_,
              "covariances": model.covariances_, "A": model.A_, "dt": np.array(model.dt_)}
    save_model(tmp_path / "complex.npz", "QuatDS", 1, arrays, meta)
    with pytest.raises(ValueError, match="array 'attractor' must be real"):
        QuatDS.load(tmp_path / "complex.npz")


# ---------------------------------------------------------------------- bad input


def test_sign_flips_are_repaired():
    _, demos = _decay_demos(n=3, seed=2)
    flipped = []
    for t, q in demos:
        q = q.copy()
        q[100:250] *= -1  # 180-degree sign flips between samples on S^3, the same rotations
        flipped.append((t, q))
    a = QuatDS(n_components=2).fit(demos)
    b = QuatDS(n_components=2).fit(flipped)
    np.testing.assert_allclose(b.A_, a.A_, atol=1e-6)
    q = Q.random_unit_quaternions(5, 1)
    np.testing.assert_allclose(b.angular_velocity(q), a.angular_velocity(q), atol=1e-6)


def test_bad_inputs_raise():
    _, demos = _decay_demos(n=2, seed=3)
    t, q = demos[0]
    zero = q.copy()
    zero[5] = 0.0
    with pytest.raises(ValueError, match="zero"):
        QuatDS(2).fit([(t, zero)])
    scaled = q * 1.1
    with pytest.raises(ValueError, match="unit"):
        QuatDS(2).fit([(t, scaled)])
    nan = q.copy()
    nan[3, 1] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        QuatDS(2).fit([(t, nan)])
    jump = q.copy()
    jump[200:] = Q.multiply(jump[200:], [0.0, 1.0, 0.0, 0.0])  # a real 180-degree rotation jump
    with pytest.raises(ValueError, match="jumps"):
        QuatDS(2).fit([(t, jump)])
    with pytest.raises(ValueError, match="samples for 4 components"):
        QuatDS(4).fit([(t[:5], q[:5])])
    with pytest.raises(ValueError, match=r"shape \(5, 4\)"):
        QuatDS(1).fit([(t[:5], q[:6])])
    with pytest.raises(ValueError, match="increasing"):
        QuatDS(1).fit([(t[::-1], q)])
    demo = Demonstration(t=t, x=np.zeros((len(t), 3)), x_dot=np.zeros((len(t), 3)))
    with pytest.raises(ValueError, match="no orientations"):
        QuatDS(1).fit([demo])
    with pytest.raises(ValueError, match="no demonstrations"):
        QuatDS(1).fit([])
    with pytest.raises(ValueError, match="n_components"):
        QuatDS(0).fit(demos)
    with pytest.raises(ValueError, match="not fitted"):
        QuatDS().angular_velocity([1.0, 0, 0, 0])


def test_bad_queries_raise(decay_model):
    _, _, model = decay_model
    with pytest.raises(ValueError, match="zero"):
        model.angular_velocity(np.zeros(4))
    with pytest.raises(ValueError, match="unit"):
        model.angular_velocity([2.0, 0, 0, 0])
    with pytest.raises(ValueError, match="frame"):
        model.angular_velocity([1.0, 0, 0, 0], frame="tool")
    with pytest.raises(ValueError, match="target"):
        model.angular_velocity([1.0, 0, 0, 0], target=np.zeros(4))
    with pytest.raises(ValueError, match="dt"):
        model.rollout([1.0, 0, 0, 0], -0.1, 3)


def test_fit_accepts_demonstration_records():
    _, demos = _decay_demos(n=3, seed=5)
    records = [
        Demonstration(t=t, x=np.zeros((len(t), 3)), x_dot=np.zeros((len(t), 3)), q=q)
        for t, q in demos
    ]
    a = QuatDS(2).fit(records)
    b = QuatDS(2).fit(demos)
    np.testing.assert_allclose(a.A_, b.A_, atol=1e-6)


# ---------------------------------------------------------------------- pos_ori data


@pytest.fixture(scope="module", params=["bottle2shelf", "openbox"])
def pos_ori_model(request, pos_ori_dir):
    from seds_drake.data import load_pos_ori

    demos = load_pos_ori(pos_ori_dir / f"{request.param}.npy")
    return request.param, demos, QuatDS().fit(demos)


@pytest.mark.data
def test_pos_ori_rollouts_reach_the_attractor(pos_ori_model):
    task, demos, model = pos_ori_model
    starts = np.array([tr[0] for tr in model.trajectories_])
    ends = model.rollout(starts, model.dt_, 999)[:, -1]
    assert np.degrees(Q.rotation_angle(ends, model.attractor_)).max() < 1.0, task
    # and from the original (unshifted) starts, each reaching its own final orientation
    for demo in demos:
        end = model.rollout(demo.q[0], model.dt_, 999, target=demo.q[-1])[-1]
        assert np.degrees(Q.rotation_angle(end, demo.q[-1])) < 1.0
    rand = model.rollout(Q.random_unit_quaternions(100, 0), model.dt_, 2000)[:, -1]
    assert np.degrees(Q.rotation_angle(rand, model.attractor_)).max() < 1.0, task


@pytest.mark.data
def test_pos_ori_lyapunov_and_dtw(pos_ori_model):
    task, _, model = pos_ori_model
    traj = model.rollout(Q.random_unit_quaternions(1000, 1), model.dt_, 100)
    v = model.lyapunov(traj.reshape(-1, 4)).reshape(1000, -1)
    rho = 1.0 - model.min_rate * model.dt_
    assert np.all(v[:, 1:] <= rho**2 * v[:, :-1] + 1e-12), task
    dtw = []
    for tr in model.trajectories_:
        rep = model.rollout(tr[0], model.dt_, len(tr) - 1)
        cost, length = Q.geodesic_dtw(rep[::4], tr[::4])
        dtw.append(np.degrees(cost / length))
    print(f"{task}: mean geodesic DTW {np.mean(dtw):.2f} deg per aligned sample")
    # Achieved: 2.80 deg (bottle2shelf) and 4.00 deg (openbox); a quarter above that.
    assert np.mean(dtw) < {"bottle2shelf": 3.5, "openbox": 5.0}[task], (task, np.mean(dtw))


def test_quaternion_plot_draws_every_pair(decay_model, tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    from seds_drake.reporting.quat_plots import plot_quaternion_reproduction

    _, _, model = decay_model
    demos = model.trajectories_[:2]
    reps = [-model.rollout(d[0], model.dt_, 50) for d in demos]  # opposite sign: flipped back
    fig = plot_quaternion_reproduction(demos, reps, model.dt_, title="t")
    axes = fig.get_axes()
    assert len(axes) == 4
    assert len(axes[0].get_lines()) == 4  # 2 reproductions + 2 demonstrations
    np.testing.assert_allclose(axes[0].get_lines()[0].get_ydata(), -reps[0][:, 0])
    fig.savefig(tmp_path / "fig.png")
    with pytest.raises(ValueError, match="as many"):
        plot_quaternion_reproduction(demos, reps[:1], model.dt_)


@pytest.mark.parametrize("frame", ["body", "world"])
@pytest.mark.parametrize("with_target", [False, True])
def test_single_point_kernel_matches_batched_path(decay_model, frame, with_target):
    from seds_drake.kernels import KERNELS

    _, _, model = decay_model
    qs = Q.random_unit_quaternions(40, 21)
    goal = Q.random_unit_quaternions(1, 22)[0] if with_target else None
    batched = model.angular_velocity(qs, target=goal, frame=frame)
    single = np.array([model.angular_velocity(q, target=goal, frame=frame) for q in qs])
    np.testing.assert_allclose(single, batched, atol=1e-12)
    # the uncompiled kernel gives the same numbers too
    shift = Q.multiply(model.attractor_, Q.conjugate(goal)) if with_target else np.eye(4)[0]
    out = np.empty(3)
    KERNELS["quatds.angular_velocity_point"].python(
        qs[0],
        shift,
        with_target,
        frame == "world",
        model.attractor_,
        model.means_,
        model._chol_inv,
        model._log_norm,
        model.A_,
        model.dt_,
        out,
    )
    np.testing.assert_allclose(out, batched[0], atol=1e-12)
    with pytest.raises(ValueError, match="zero"):
        model.angular_velocity(np.zeros(4), target=goal, frame=frame)
    with pytest.raises(ValueError, match="NaN"):
        model.angular_velocity(np.array([np.nan, 0, 0, 1.0]), target=goal, frame=frame)
