#!/usr/bin/python3
"""make_motion_vectors.py — oracle vectors for ref/infer/motion.c (tests/test_motion.c).

An independent numpy/PyTorch implementation of HumanML3D's motion
representation, written from the facts of doc/model.md "The motion representation" and the
HumanML3D motion_representation notebook (process_file without the skeleton
retarget, uniform_skeleton, recover_from_ric, the quaternion helpers of
common/quaternion.py):

  vectors/ref/motion/{t2m,kit}_joints.npy     (T, J, 3)  synthetic input motion
  vectors/ref/motion/{t2m,kit}_feats.npy      (T-1, F)   process_file features
  vectors/ref/motion/{t2m,kit}_processed.npy  (T, J, 3)  floor/origin/face +z positions
  vectors/ref/motion/{t2m,kit}_recovered.npy  (T-1, J, 3) recover_from_ric(feats)
  vectors/ref/motion/{t2m,kit}_ric_feats.npy  (T, F)     random de-normalised features
  vectors/ref/motion/{t2m,kit}_ric_joints.npy (T, J, 3)  recover_from_ric of them
  vectors/ref/motion/{t2m,kit}_ric_gjoints.npy (T, J, 3) an upstream gradient
  vectors/ref/motion/{t2m,kit}_ric_gfeats.npy (T, F)     its autograd VJP
  vectors/ref/motion/t2m_turn_{joints,feats}.npy       a clip spinning past 180 degrees
                                              (the root sign fix; see ref/infer/motion.c)
  vectors/ref/motion/t2m_retarget_in.npy      (T, J, 3)  joints to retarget
  vectors/ref/motion/t2m_retarget_offsets.npy (J, 3)    target bones
  vectors/ref/motion/t2m_retarget_out.npy     (T, J, 3)  uniform_skeleton(joints)

Deterministic (fixed seeds, float64 inside, float32 files).  Run from the
repository root: /usr/bin/python3 tools/make_motion_vectors.py
"""
import os

import numpy as np
import torch
from scipy.ndimage import gaussian_filter1d

OUT = "vectors/ref/motion"

# ---- skeletons (doc/model.md "The motion representation") -----------------------------------------
T2M = dict(
    J=22,
    chains=[[0, 2, 5, 8, 11], [0, 1, 4, 7, 10], [0, 3, 6, 9, 12, 15], [9, 14, 17, 19, 21],
            [9, 13, 16, 18, 20]],
    raw=np.array([[0, 0, 0], [1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, -1, 0],
                  [0, 1, 0], [0, -1, 0], [0, -1, 0], [0, 1, 0], [0, 0, 1], [0, 0, 1],
                  [0, 1, 0], [1, 0, 0], [-1, 0, 0], [0, 0, 1]] + [[0, -1, 0]] * 6, float),
    face=[2, 1, 17, 16], fid_l=[7, 10], fid_r=[8, 11], leg=(5, 8), thre=0.002)
KIT = dict(
    J=21,
    chains=[[0, 11, 12, 13, 14, 15], [0, 16, 17, 18, 19, 20], [0, 1, 2, 3, 4], [3, 5, 6, 7],
            [3, 8, 9, 10]],
    raw=np.array([[0, 0, 0], [0, 1, 0], [0, 1, 0], [0, 1, 0], [0, 1, 0], [1, 0, 0], [0, -1, 0],
                  [0, -1, 0], [-1, 0, 0], [0, -1, 0], [0, -1, 0], [1, 0, 0], [0, -1, 0],
                  [0, -1, 0], [0, 0, 1], [0, 0, 1], [-1, 0, 0], [0, -1, 0], [0, -1, 0],
                  [0, 0, 1], [0, 0, 1]], float),
    face=[11, 16, 5, 8], fid_l=[19, 20], fid_r=[14, 15], leg=(17, 18), thre=0.05)


def parents(sk):
    p = [-1] * sk["J"]
    for c in sk["chains"]:
        for a, b in zip(c[:-1], c[1:]):
            p[b] = a
    return p


# ---- quaternions (w, x, y, z), numpy float64 --------------------------------
def qmul(q, r):
    w0, x0, y0, z0 = np.moveaxis(q, -1, 0)
    w1, x1, y1, z1 = np.moveaxis(r, -1, 0)
    return np.stack([w0 * w1 - x0 * x1 - y0 * y1 - z0 * z1,
                     w0 * x1 + x0 * w1 + y0 * z1 - z0 * y1,
                     w0 * y1 - x0 * z1 + y0 * w1 + z0 * x1,
                     w0 * z1 + x0 * y1 - y0 * x1 + z0 * w1], -1)


def qinv(q):
    return q * np.array([1, -1, -1, -1.0])


def qrot(q, v):
    q, v = np.broadcast_arrays(q, np.concatenate([np.zeros(v.shape[:-1] + (1,)), v], -1))
    return qmul(qmul(q, v), qinv(q))[..., 1:]  # q v q^-1, a different formula from the C code


def qbetween(v0, v1):
    v0, v1 = np.broadcast_arrays(v0, v1)
    w = np.sqrt((v0 ** 2).sum(-1) * (v1 ** 2).sum(-1)) + (v0 * v1).sum(-1)
    q = np.concatenate([w[..., None], np.cross(v0, v1)], -1)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def quat_to_matrix(q):
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = np.moveaxis(q, -1, 0)
    m = np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w),
                  2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w),
                  2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1)
    return m.reshape(q.shape[:-1] + (3, 3))


def unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


# ---- HumanML3D procedures ---------------------------------------------------
def facing(P, face, ik_order):
    """Facing direction (unnormalised cross(y, unit(across))).  The IK of
    HumanML3D reads the face joints as (l_hip, r_hip, sdr_r, sdr_l)."""
    a, b, c, d = face
    hips = P[..., b, :] - P[..., a, :] if ik_order else P[..., a, :] - P[..., b, :]
    across = unit(hips + P[..., c, :] - P[..., d, :])
    return np.cross(np.array([0, 1.0, 0]), across)


def inverse_kinematics(P, sk, smooth):
    fwd = facing(P, sk["face"], True)
    if smooth:
        fwd = gaussian_filter1d(fwd, 20, axis=0, mode="nearest")
    fwd = unit(fwd)
    root = qbetween(fwd, np.array([0, 0, 1.0]))
    quat = np.zeros(P.shape[:-1] + (4,))
    quat[:, 0] = root
    for chain in sk["chains"]:
        R = root
        for a, b in zip(chain[:-1], chain[1:]):
            v = unit(P[:, b] - P[:, a])
            loc = qmul(qinv(R), qbetween(sk["raw"][b][None], v))
            quat[:, b] = loc
            R = qmul(R, loc)
    return quat


def process_file(joints, sk, fix_root_sign=True):
    """fix_root_sign: make the root quaternions sign-continuous (qfix on joint
    0) before the yaw velocity, as ref/infer/motion.c does; False is HumanML3D as
    published, whose yaw step has the wrong sign where the facing passes
    through -z."""
    P = joints.astype(np.float64).copy()
    P[..., 1] -= P[..., 1].min()
    P -= P[0, 0] * np.array([1, 0, 1.0])
    f0 = unit(facing(P[0], sk["face"], False))
    P = qrot(qbetween(f0, np.array([0, 0, 1.0]))[None, None], P)
    glob = P.copy()

    def contact(fid):
        d2 = ((P[1:, fid] - P[:-1, fid]) ** 2).sum(-1)
        return (d2 < sk["thre"]).astype(np.float64)

    feet_l, feet_r = contact(sk["fid_l"]), contact(sk["fid_r"])
    quat = inverse_kinematics(P, sk, smooth=True)
    m = quat_to_matrix(quat)
    cont6d = np.concatenate([m[..., 0], m[..., 1]], -1)
    if fix_root_sign:
        for t in range(1, len(quat)):
            if np.dot(quat[t, 0], quat[t - 1, 0]) < 0:
                quat[t, 0] = -quat[t, 0]
    r_rot = quat[:, 0]
    velocity = qrot(r_rot[1:], P[1:, 0] - P[:-1, 0])
    r_velocity = qmul(r_rot[1:], qinv(r_rot[:-1]))
    ric = P.copy()
    ric[..., 0] -= P[:, 0:1, 0]
    ric[..., 2] -= P[:, 0:1, 2]
    ric = qrot(r_rot[:, None], ric)
    T = len(P)
    root = np.concatenate([np.arcsin(r_velocity[:, 2:3]), velocity[:, [0, 2]], ric[:-1, 0, 1:2]], -1)
    local_vel = qrot(r_rot[:-1, None], glob[1:] - glob[:-1]).reshape(T - 1, -1)
    feats = np.concatenate([root, ric[:-1, 1:].reshape(T - 1, -1),
                            cont6d[:-1, 1:].reshape(T - 1, -1), local_vel, feet_l, feet_r], -1)
    return feats, glob


def recover_from_ric_torch(f, J):
    """doc/model.md "recover_from_ric", torch (differentiable)."""
    rot_vel = f[:, 0]
    ang = torch.cat([torch.zeros(1, dtype=f.dtype), torch.cumsum(rot_vel[:-1], 0)])
    zero = torch.zeros_like(ang)
    qi = torch.stack([torch.cos(ang), zero, -torch.sin(ang), zero], -1)  # inverse of q_t

    def rot(q, v):
        u = q[..., 1:]
        uv = torch.cross(u, v, dim=-1)
        return v + 2 * (q[..., :1] * uv + torch.cross(u, uv, dim=-1))

    step = torch.stack([f[:-1, 1], torch.zeros_like(f[:-1, 1]), f[:-1, 2]], -1)
    step = torch.cat([torch.zeros(1, 3, dtype=f.dtype), step], 0)
    r = torch.cumsum(rot(qi, step), 0)
    r = torch.stack([r[:, 0], f[:, 3], r[:, 2]], -1)
    ric = f[:, 4:4 + 3 * (J - 1)].reshape(-1, J - 1, 3)
    p = rot(qi[:, None].expand(-1, J - 1, 4), ric)
    p = p + torch.stack([r[:, 0], torch.zeros_like(r[:, 0]), r[:, 2]], -1)[:, None]
    return torch.cat([r[:, None], p], 1)


def uniform_skeleton(joints, tgt_offsets, sk):
    par = parents(sk)
    P = joints.astype(np.float64)
    src = np.zeros_like(tgt_offsets)
    for j in range(1, sk["J"]):
        src[j] = sk["raw"][j] * np.linalg.norm(P[0, j] - P[0, par[j]])
    l1, l2 = sk["leg"]
    scale = (np.abs(tgt_offsets[l1]).max() + np.abs(tgt_offsets[l2]).max()) / \
            (np.abs(src[l1]).max() + np.abs(src[l2]).max())
    quat = inverse_kinematics(P, sk, smooth=False)
    out = np.zeros_like(P)
    out[:, 0] = P[:, 0] * scale
    for chain in sk["chains"]:
        R = quat[:, 0]
        for a, b in zip(chain[:-1], chain[1:]):
            R = qmul(R, quat[:, b])
            out[:, b] = qrot(R, np.broadcast_to(tgt_offsets[b], R.shape[:-1] + (3,))) + out[:, a]
    return out


# ---- a synthetic walking-and-turning body ------------------------------------
def rest_pose(J):
    """Parent -> joint rest offsets (metres) of a ~1.75 m person facing +z,
    left at +x (T2M) — the KIT body uses the same limbs on its own indices."""
    if J == 22:
        off = {1: (0.07, -0.09, 0), 2: (-0.07, -0.09, 0), 3: (0, 0.11, -0.01), 4: (0.01, -0.38, 0),
               5: (-0.01, -0.38, 0), 6: (0, 0.13, 0.01), 7: (0, -0.40, -0.03), 8: (0, -0.40, -0.03),
               9: (0, 0.06, 0.01), 10: (0.01, -0.05, 0.12), 11: (-0.01, -0.05, 0.12),
               12: (0, 0.21, -0.02), 13: (0.08, 0.11, -0.01), 14: (-0.08, 0.11, -0.01),
               15: (0, 0.09, 0.05), 16: (0.11, 0.03, -0.01), 17: (-0.11, 0.03, -0.01),
               18: (0.05, -0.25, 0), 19: (-0.05, -0.25, 0), 20: (0.02, -0.25, 0.02),
               21: (-0.02, -0.25, 0.02)}
        swing = {1: 1, 2: -1, 4: 1, 5: -1, 16: -1, 17: 1, 18: -1, 19: 1}  # leg/arm phase
    else:  # KIT: 11-15 right leg, 16-20 left leg, 5-7 right arm, 8-10 left arm
        off = {1: (0, 0.10, 0), 2: (0, 0.15, 0), 3: (0, 0.20, 0), 4: (0, 0.15, 0.03),
               5: (-0.19, -0.05, 0), 6: (-0.03, -0.27, 0), 7: (0, -0.25, 0.02),
               8: (0.19, -0.05, 0), 9: (0.03, -0.27, 0), 10: (0, -0.25, 0.02),
               11: (-0.08, -0.05, 0), 12: (0, -0.42, 0), 13: (0, -0.41, -0.03),
               14: (0, -0.05, 0.06), 15: (0, 0, 0.08),
               16: (0.08, -0.05, 0), 17: (0, -0.42, 0), 18: (0, -0.41, -0.03),
               19: (0, -0.05, 0.06), 20: (0, 0, 0.08)}
        swing = {11: -1, 16: 1, 12: -1, 17: 1, 5: 1, 8: -1, 6: 1, 9: -1}
    rest = np.zeros((J, 3))
    for j, v in off.items():
        rest[j] = v
    return rest, swing


def axis_angle_quat(axis, ang):
    axis = np.asarray(axis, float)
    return np.concatenate([np.cos(ang / 2)[..., None], np.sin(ang / 2)[..., None] * axis], -1)


def synth_motion(sk, T, yaw0, seed):
    rng = np.random.default_rng(seed)
    J = sk["J"]
    rest, swing = rest_pose(J)
    par = parents(sk)
    order = [0] + [b for c in sk["chains"] for b in c[1:]]
    t = np.arange(T)
    phase = 2 * np.pi * t / 22.0
    yaw = yaw0 + 0.035 * t + 0.2 * np.sin(t / 9.0)  # turning walk
    speed = 0.055 + 0.01 * np.sin(t / 5.0)  # m/frame (1.1 m/s at 20 fps)
    root = np.zeros((T, 3))
    root[:, 0] = np.cumsum(speed * np.sin(yaw)) + 0.7
    root[:, 2] = np.cumsum(speed * np.cos(yaw)) - 1.3
    root[:, 1] = 0.93 + 0.02 * np.cos(2 * phase) + 0.05
    local = np.zeros((T, J, 4))
    local[..., 0] = 1
    for j in range(1, J):
        a = 0.05 * rng.standard_normal() * np.sin(phase + rng.uniform(0, 6))
        local[:, j] = axis_angle_quat(unit(rng.standard_normal(3)), a)
    for j, s in swing.items():
        amp = 0.5 if j in (1, 2, 11, 16, 16, 17, 18) else 0.35
        local[:, j] = qmul(local[:, j], axis_angle_quat([1, 0, 0], s * amp * np.sin(phase)))
    glob_q = np.zeros((T, J, 4))
    glob_q[:, 0] = axis_angle_quat([0, 1, 0], yaw)
    P = np.zeros((T, J, 3))
    P[:, 0] = root
    for j in order[1:]:
        p = par[j]
        glob_q[:, j] = qmul(glob_q[:, p], local[:, j])
        P[:, j] = P[:, p] + qrot(glob_q[:, p], np.broadcast_to(rest[j], (T, 3)))
    return P


def save(name, a):
    np.save(os.path.join(OUT, name), np.ascontiguousarray(a, dtype=np.float32))


def main():
    os.makedirs(OUT, exist_ok=True)
    for tag, sk, T in (("t2m", T2M, 40), ("kit", KIT, 30)):
        J = sk["J"]
        joints = synth_motion(sk, T, yaw0=0.7 if tag == "t2m" else -2.0, seed=1 if tag == "t2m" else 2)
        joints = joints.astype(np.float32).astype(np.float64)  # what the C code reads
        feats, glob = process_file(joints, sk)
        rec = recover_from_ric_torch(torch.from_numpy(feats), J).numpy()
        # recover_from_ric starts at yaw 0 while the IK's (smoothed) root
        # rotation r_0 of frame 0 is not the identity: the recovered motion is
        # the processed one turned rigidly by r_0 about the origin.
        r0 = inverse_kinematics(glob, sk, smooth=True)[0, 0]
        err = np.abs(rec - qrot(r0[None, None], glob[:-1])).max()
        assert err < 1e-9, f"{tag}: oracle round trip {err}"
        save(f"{tag}_joints.npy", joints)
        save(f"{tag}_feats.npy", feats)
        save(f"{tag}_processed.npy", glob)
        save(f"{tag}_recovered.npy", rec)
        print(f"{tag}: feats {feats.shape}, oracle round trip {err:.2e} m, frame-0 yaw "
              f"{np.degrees(2 * np.arcsin(r0[2])):.2f} deg, contacts {feats[:, -4:].mean():.2f}")

        # recover_from_ric and its autograd VJP on random de-normalised features
        g = torch.Generator().manual_seed(5 + J)
        F = feats.shape[1]
        Tr = 12
        f = torch.randn(Tr, F, generator=g, dtype=torch.float64) * 0.3
        f[:, 0] *= 0.2
        f[:, 1:3] *= 0.2
        f[:, 3] += 0.9
        f = f.float().double().requires_grad_(True)
        jr = recover_from_ric_torch(f, J)
        gj = torch.randn(jr.shape, generator=g, dtype=torch.float64).float().double()
        (jr * gj).sum().backward()
        save(f"{tag}_ric_feats.npy", f.detach().numpy())
        save(f"{tag}_ric_joints.npy", jr.detach().numpy())
        save(f"{tag}_ric_gjoints.npy", gj.numpy())
        save(f"{tag}_ric_gfeats.npy", f.grad.numpy())

    # a clip turning 1.2 times on the spot (7 degrees a frame): its facing
    # passes through -z, where HumanML3D's published yaw step flips sign
    T = 60
    P = synth_motion(T2M, T, 0.0, seed=4)
    for t in range(T):
        q = axis_angle_quat([0, 1, 0], np.array(2 * np.pi * 1.2 * t / T))
        P[t] = qrot(q[None], P[t] - P[t, :1]) + P[t, :1]
    P = P.astype(np.float32).astype(np.float64)
    feats, glob = process_file(P, T2M)
    rec = recover_from_ric_torch(torch.from_numpy(feats), 22).numpy()
    r0 = inverse_kinematics(glob, T2M, smooth=True)[0, 0]
    err = np.abs(rec - qrot(r0[None, None], glob[:-1])).max()
    assert err < 1e-9, f"turn: oracle round trip {err}"
    f_pub, _ = process_file(P, T2M, fix_root_sign=False)
    rec_pub = recover_from_ric_torch(torch.from_numpy(f_pub), 22).numpy()
    err_pub = np.abs(rec_pub - qrot(r0[None, None], glob[:-1])).max()
    assert err_pub > 1e-2, "the published sign glitch should show on this clip"
    save("t2m_turn_joints.npy", P)
    save("t2m_turn_feats.npy", feats)
    print(f"turn: round trip {err:.2e} m with the sign fix, {err_pub:.3f} m as published "
          f"({int((np.abs(feats[:, 0] - f_pub[:, 0]) > 1e-9).sum())} yaw steps differ)")

    # uniform_skeleton onto a slightly different body (T2M)
    joints = synth_motion(T2M, 20, yaw0=0.3, seed=3).astype(np.float32).astype(np.float64)
    rest, _ = rest_pose(22)
    tgt = np.zeros((22, 3))
    for j in range(1, 22):
        tgt[j] = T2M["raw"][j] * np.linalg.norm(rest[j]) * (1.08 if j in (4, 5, 7, 8) else 0.97)
    tgt = tgt.astype(np.float32).astype(np.float64)
    out = uniform_skeleton(joints, tgt, T2M)
    save("t2m_retarget_in.npy", joints)
    save("t2m_retarget_offsets.npy", tgt)
    save("t2m_retarget_out.npy", out)
    print("retarget:", out.shape)


if __name__ == "__main__":
    main()
