#!/usr/bin/python3
"""humanml3d_process.py — oracle features: HumanML3D's process_file reimplemented in numpy.

Written from a reading of the dataset's own code (EricGuo5513/HumanML3D:
motion_representation.ipynb process_file and uniform_skeleton,
common/skeleton.py inverse_kinematics_np / forward_kinematics_np,
common/quaternion.py, paramUtil.py), numpy only.  The dataset's quaternion
helpers run in torch float32 (qbetween_np, qmul_np, qrot_np, qinv_np,
quaternion_to_cont6d_np all cast to .float()); the facing directions, the
Gaussian filter and the bone directions are numpy float64.  This script
keeps the same precision at each step, so that it is an oracle for
`mola features` (doc/data.md "mola features") to about 1e-6.

  /usr/bin/python3 tools/humanml3d_process.py J.npy X.npy [--kit] [--no-retarget]
        [--target REF.npy] [--fix-yaw-wrap]

J.npy is (T, 22, 3) (or (T, 21, 3) with --kit) joint positions; X.npy gets
the (T-1, 263) (or 251) features.  --target gives the target skeleton: the
bones of frame 0 of REF.npy (HumanML3D: frame 0 of its joints/000021.npy,
KIT 03950).  --fix-yaw-wrap makes the root rotations sign-continuous before
the yaw velocity (doc/differences.md).  The input is read as float64 (as
the dataset's retarget output is).  tools/make_features_vectors.sh makes the
committed vectors with it.
"""
import sys

import numpy as np

F32 = np.float32

# paramUtil.py: t2m / kit raw offsets, kinematic chains; motion_representation:
# face_joint_indx, fid_l, fid_r, l_idx1/l_idx2, the foot threshold.
T2M = dict(
    J=22,
    chains=[[0, 2, 5, 8, 11], [0, 1, 4, 7, 10], [0, 3, 6, 9, 12, 15], [9, 14, 17, 19, 21],
            [9, 13, 16, 18, 20]],
    raw=np.array([[0, 0, 0], [1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, -1, 0],
                  [0, 1, 0], [0, -1, 0], [0, -1, 0], [0, 1, 0], [0, 0, 1], [0, 0, 1],
                  [0, 1, 0], [1, 0, 0], [-1, 0, 0], [0, 0, 1]] + [[0, -1, 0]] * 6),
    face=[2, 1, 17, 16], fid_l=[7, 10], fid_r=[8, 11], leg=(5, 8), thre=0.002)
KIT = dict(
    J=21,
    chains=[[0, 11, 12, 13, 14, 15], [0, 16, 17, 18, 19, 20], [0, 1, 2, 3, 4], [3, 5, 6, 7],
            [3, 8, 9, 10]],
    raw=np.array([[0, 0, 0], [0, 1, 0], [0, 1, 0], [0, 1, 0], [0, 1, 0], [1, 0, 0], [0, -1, 0],
                  [0, -1, 0], [-1, 0, 0], [0, -1, 0], [0, -1, 0], [1, 0, 0], [0, -1, 0],
                  [0, -1, 0], [0, 0, 1], [0, 0, 1], [-1, 0, 0], [0, -1, 0], [0, -1, 0],
                  [0, 0, 1], [0, 0, 1]]),
    face=[11, 16, 5, 8], fid_l=[19, 20], fid_r=[14, 15], leg=(17, 18), thre=0.05)


def parents(sk):
    p = [-1] * sk["J"]
    for c in sk["chains"]:
        for a, b in zip(c[:-1], c[1:]):
            p[b] = a
    return p


# ---- quaternions (w, x, y, z), float32 like common/quaternion.py's *_np ----
def qmul(q, r):
    """q r with the terms in qmul's order (the outer product r q^T, float32)."""
    q, r = np.broadcast_arrays(np.asarray(q, F32), np.asarray(r, F32))
    q0, q1, q2, q3 = np.moveaxis(q, -1, 0)
    r0, r1, r2, r3 = np.moveaxis(r, -1, 0)
    return np.stack([r0 * q0 - r1 * q1 - r2 * q2 - r3 * q3,
                     r0 * q1 + r1 * q0 - r2 * q3 + r3 * q2,
                     r0 * q2 + r1 * q3 + r2 * q0 - r3 * q1,
                     r0 * q3 - r1 * q2 + r2 * q1 + r3 * q0], -1)


def qinv(q):
    return np.asarray(q, F32) * np.array([1, -1, -1, -1], F32)


def qrot(q, v):
    q, v = np.asarray(q, F32), np.asarray(v, F32)
    q = np.broadcast_to(q, v.shape[:-1] + (4,))
    u = q[..., 1:]
    uv = np.cross(u, v)
    uuv = np.cross(u, uv)
    return v + F32(2) * (q[..., :1] * uv + uuv)


def qbetween(v0, v1):
    v0, v1 = np.broadcast_arrays(np.asarray(v0, F32), np.asarray(v1, F32))
    v = np.cross(v0, v1)
    w = np.sqrt((v0 ** 2).sum(-1, keepdims=True) * (v1 ** 2).sum(-1, keepdims=True)) + \
        (v0 * v1).sum(-1, keepdims=True)
    q = np.concatenate([w, v], -1)
    return q / np.sqrt((q * q).sum(-1, keepdims=True))


def quat_to_cont6d(q):
    q = np.asarray(q, F32)
    r, i, j, k = np.moveaxis(q, -1, 0)
    two_s = F32(2) / (q * q).sum(-1)
    c0 = np.stack([1 - two_s * (j * j + k * k), two_s * (i * j + k * r), two_s * (i * k - j * r)], -1)
    c1 = np.stack([two_s * (i * j - k * r), 1 - two_s * (i * i + k * k), two_s * (j * k + i * r)], -1)
    return np.concatenate([c0, c1], -1)


def gaussian_nearest(x, sigma):
    """scipy.ndimage.gaussian_filter1d(x, sigma, axis=0, mode='nearest'), truncate 4."""
    radius = int(4.0 * sigma + 0.5)
    k = np.arange(-radius, radius + 1)
    w = np.exp(-0.5 / (sigma * sigma) * k * k)
    w /= w.sum()
    idx = np.clip(np.arange(len(x))[:, None] + k[None], 0, len(x) - 1)
    return (x[idx] * w[None, :, None]).sum(1)


def unit64(v):
    return v / np.sqrt((v ** 2).sum(-1))[..., None]


# ---- common/skeleton.py ----------------------------------------------------
def offsets_of(pose, sk):
    """Skeleton.get_offsets_joints: raw offset times the bone length (float32)."""
    par = parents(sk)
    out = sk["raw"].astype(F32).copy()
    for j in range(1, sk["J"]):
        out[j] = F32(np.linalg.norm(pose[j] - pose[par[j]])) * out[j]
    return out


def inverse_kinematics(joints, sk, smooth):
    # the IK unpacks face_joint_idx as (l_hip, r_hip, sdr_r, sdr_l)
    l_hip, r_hip, sdr_r, sdr_l = sk["face"]
    across = (joints[:, r_hip] - joints[:, l_hip]) + (joints[:, sdr_r] - joints[:, sdr_l])
    across = unit64(across)
    forward = np.cross(np.array([[0, 1, 0]]), across, axis=-1)
    if smooth:
        forward = gaussian_nearest(forward.astype(np.float64), 20)
    forward = unit64(forward)
    root = qbetween(forward, np.array([[0, 0, 1]]).repeat(len(forward), 0))
    # common/skeleton.py as the dataset was made (legacy/common/skeleton.py):
    # root_quat[0] = (1, 0, 0, 0) before the chains
    root[0] = np.array([1.0, 0.0, 0.0, 0.0])
    quat = np.zeros(joints.shape[:-1] + (4,))
    quat[:, 0] = root
    for chain in sk["chains"]:
        R = root
        for a, b in zip(chain[:-1], chain[1:]):
            u = sk["raw"][b][None].repeat(len(joints), 0)
            v = joints[:, b] - joints[:, a]
            v = v / np.sqrt((v ** 2).sum(-1))[:, None]
            loc = qmul(qinv(R), qbetween(u, v))
            quat[:, b] = loc
            R = qmul(R, loc)
    return quat


def forward_kinematics(quat, root_pos, offsets, sk):
    joints = np.zeros(quat.shape[:-1] + (3,))
    joints[:, 0] = root_pos
    for chain in sk["chains"]:
        R = quat[:, 0]
        for a, b in zip(chain[:-1], chain[1:]):
            R = qmul(R, quat[:, b])
            joints[:, b] = qrot(R, np.broadcast_to(offsets[b], (len(quat), 3))) + joints[:, a]
    return joints


def uniform_skeleton(positions, tgt_offsets, sk):
    src = offsets_of(positions[0], sk)
    l1, l2 = sk["leg"]
    scale = (np.abs(tgt_offsets[l1]).max() + np.abs(tgt_offsets[l2]).max()) / \
        (np.abs(src[l1]).max() + np.abs(src[l2]).max())
    quat = inverse_kinematics(positions, sk, smooth=False)
    return forward_kinematics(quat, positions[:, 0] * scale, tgt_offsets, sk)


# ---- motion_representation process_file ------------------------------------
def process_file(positions, sk, tgt_offsets=None, fix_yaw_wrap=False):
    """Returns (features (T-1, 12 J - 1), global positions (T, J, 3))."""
    positions = np.array(positions)
    if tgt_offsets is not None:
        positions = uniform_skeleton(positions, tgt_offsets, sk)
    positions[:, :, 1] -= positions.min(axis=0).min(axis=0)[1]
    root_pos_init = positions[0].copy()
    positions = positions - root_pos_init[0] * np.array([1, 0, 1])
    r_hip, l_hip, sdr_r, sdr_l = sk["face"]
    across = (root_pos_init[r_hip] - root_pos_init[l_hip]) + \
        (root_pos_init[sdr_r] - root_pos_init[sdr_l])
    across = across / np.sqrt((across ** 2).sum(-1))
    forward = np.cross(np.array([[0, 1, 0]]), across, axis=-1)
    forward = forward / np.sqrt((forward ** 2).sum(-1))[..., None]
    q0 = qbetween(forward, np.array([[0, 0, 1]]))
    positions = qrot(np.ones(positions.shape[:-1] + (4,)) * q0, positions)
    glob = positions.copy()

    def contact(fid):
        d2 = ((positions[1:, fid] - positions[:-1, fid]) ** 2).sum(-1)
        return (d2 < sk["thre"]).astype(F32)

    feet_l, feet_r = contact(sk["fid_l"]), contact(sk["fid_r"])
    quat = inverse_kinematics(positions, sk, smooth=True)
    cont6d = quat_to_cont6d(quat)
    r_rot = quat[:, 0].copy()
    if fix_yaw_wrap:  # qfix on the root (doc/differences.md), not in process_file
        for t in range(1, len(r_rot)):
            if np.dot(r_rot[t], r_rot[t - 1]) < 0:
                r_rot[t] = -r_rot[t]
    velocity = qrot(r_rot[1:], positions[1:, 0] - positions[:-1, 0])
    r_velocity = qmul(r_rot[1:], qinv(r_rot[:-1]))
    ric = positions.copy()
    ric[..., 0] -= ric[:, 0:1, 0]
    ric[..., 2] -= ric[:, 0:1, 2]
    ric = qrot(np.repeat(r_rot[:, None], ric.shape[1], 1), ric)
    T = len(positions)
    root = np.concatenate([np.arcsin(r_velocity[:, 2:3]), velocity[:, [0, 2]], ric[:-1, 0, 1:2]], -1)
    local_vel = qrot(np.repeat(r_rot[:-1, None], glob.shape[1], 1), glob[1:] - glob[:-1])
    data = np.concatenate([root, ric[:-1, 1:].reshape(T - 1, -1),
                           cont6d[:-1, 1:].reshape(T - 1, -1), local_vel.reshape(T - 1, -1),
                           feet_l, feet_r], -1)
    return data, glob


def main(argv):
    args = [a for a in argv if not a.startswith("--")]
    sk = KIT if "--kit" in argv else T2M
    joints = np.load(args[0]).astype(np.float64)
    tgt = None
    if "--target" in argv:
        ref = np.load(argv[argv.index("--target") + 1]).astype(np.float64)
        args.remove(argv[argv.index("--target") + 1])
        tgt = offsets_of(ref.reshape(-1, sk["J"], 3)[0], sk)
    elif "--no-retarget" not in argv:
        sys.exit("humanml3d_process.py: give --target REF.npy or --no-retarget")
    feats, _ = process_file(joints, sk, tgt, "--fix-yaw-wrap" in argv)
    np.save(args[1], feats.astype(F32))


if __name__ == "__main__":
    main(sys.argv[1:])
