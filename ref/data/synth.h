/* synth.h — a procedural motion corpus in HumanML3D format (doc/data.md).
 *
 * A parametric 22-joint body (SMPL joint order of doc/model.md "Skeleton";
 * bone lengths from anthropometric proportions of the stature,
 * 1.6-1.9 m) is animated by per-family controllers (walk, run, jump, wave,
 * ...).  Feet follow planned footholds through a two-bone analytic leg IK, so
 * a planted foot does not move; the pelvis height is clamped so every planted
 * foot stays reachable.  Each joint carries a global rotation G (3x3), and
 * positions come from forward kinematics p_child = p_joint + G_joint ·
 * offset_child, so the same motion can be written as BVH and read back.
 *
 * Units: metres, y up, the body faces +z at frame 0 with its left on +x,
 * 20 frames per second.  Everything is deterministic for a seed (mola_rng of
 * arch/mola_arch.h; no libc rand, no time).
 */
#ifndef MOLA_SYNTH_H
#define MOLA_SYNTH_H

#include <stdint.h>

#define SYNTH_J 22
#define SYNTH_FPS 20
#define SYNTH_MIN_ROWS 40   /* feature rows per clip: 40 .. 196 (joints frames: +1) */
#define SYNTH_MAX_ROWS 196
#define SYNTH_MAX_FRAMES (SYNTH_MAX_ROWS + 1)
#define SYNTH_CAPTIONS 3
#define SYNTH_CAPTION_LEN 160

/* Motion families; every clip belongs to one (named in its captions). */
typedef enum {
    SYN_WALK = 0,
    SYN_RUN,
    SYN_JOG,
    SYN_WALK_BACK,
    SYN_SIDE_STEP,
    SYN_TURN,
    SYN_CIRCLE,
    SYN_JUMP,
    SYN_JUMP_FORWARD,
    SYN_SQUAT,
    SYN_WAVE,
    SYN_RAISE_ARMS,
    SYN_KICK,
    SYN_BOW,
    SYN_WALK_TURN,       /* walks forward then turns left / right */
    SYN_WALK_TURN_BACK,  /* walks forward, turns around, walks back */
    SYN_WALK_STOP_WAVE,  /* walks forward, stops, waves */
    /* the v2 set adds these (SYNTH_V2) */
    SYN_SIT_DOWN,        /* sits down on a chair (and stands back up) */
    SYN_STAND_UP,        /* starts seated, stands up */
    SYN_PUNCH,           /* punches with the left / right / both fists */
    SYN_THROW,           /* an overhand throw with the left / right hand */
    SYN_WALK_STOP_START, /* walks, stops, walks on (once or twice) */
    SYN_CROUCH,          /* crouches down low (and rises) */
    SYN_CRAWL,           /* crawls on hands and knees, forward or backwards */
    SYN_DANCE_STEP,      /* dance: side steps left and right with the arms */
    SYN_SPIN,            /* spins in place, once or twice, either way */
    SYN_N_FAMILIES
} synth_family;

/* Family sets ("corpus versions").  v1: the 17 families up to
 * SYN_WALK_STOP_WAVE with their original captions; the committed bundled
 * model, its .q8 and the vectors were made on v1 corpora, and a v1 corpus is
 * byte-identical to what the code made before v2 existed.  v2 (the default):
 * all SYN_N_FAMILIES families, and more caption templates for the v1 ones
 * (paraphrases, direction words, counts); the motions of the v1 families are
 * the same as in v1 for a seed.  A set is frozen once a committed model or
 * checkpoint was trained on it: a change of motion or caption goes into a
 * new version (v2's motions are: models/training/stage1 trains on them). */
#define SYNTH_V1 1
#define SYNTH_V2 2
#define SYNTH_DEFAULT_VERSION SYNTH_V2
#define SYN_N_FAMILIES_V1 (SYN_WALK_STOP_WAVE + 1)

/* Families of a set (17 for v1, SYN_N_FAMILIES for v2); 0 for an unknown version. */
int synth_n_families(int version);
/* "v1" / "v2" -> SYNTH_V1 / SYNTH_V2; 0 for anything else. */
int synth_version_parse(const char *name);

/* Short family name ("walk", "run", ..., "walk_turn"). */
const char *synth_family_name(int family);

/* The body: rest offsets (parent -> joint, metres) and its stature. */
typedef struct {
    double offset[SYNTH_J][3];
    double height;       /* stature, floor to the top of the head, metres */
    double leg_thigh, leg_shin;
    double ankle_y, toe_y; /* standing heights of the ankle and foot joints */
} synth_body;

/* Make a body of the given stature (metres) with small proportion changes
 * drawn from seed (0 = the mean proportions). */
void synth_body_make(synth_body *b, double height, uint64_t seed);

/* SMPL parents of the 22 joints (-1 for the pelvis). */
extern const int synth_parent[SYNTH_J];

/* One clip. */
typedef struct {
    int family;
    int T;                                  /* joint frames, 41 .. 197 */
    float joints[SYNTH_MAX_FRAMES][SYNTH_J][3];  /* metres, y up, floor at y = 0 */
    double rot[SYNTH_MAX_FRAMES][SYNTH_J][9];    /* global rotations, row major */
    synth_body body;
    char captions[SYNTH_CAPTIONS][SYNTH_CAPTION_LEN];
} synth_clip;

/* Make clip number `index` of a corpus of family set `version` with `seed`:
 * family = index modulo synth_n_families(version) (a round robin, so every
 * family appears in any corpus of that many clips), parameters from the rng.
 * Never fails (an unknown version is read as SYNTH_DEFAULT_VERSION). */
void synth_make_clip(synth_clip *c, int version, uint64_t seed, long index);
/* Make a clip of a given family (params from seed) with the captions of
 * `version` (a family outside the set becomes SYN_WALK). */
void synth_make_family(synth_clip *c, int version, int family, uint64_t seed);

/* One example caption per family (for `mola synth --list`): the first
 * caption of the family's clip of seed 1. */
void synth_example_caption(char *out, int n, int version, int family);

/* Foot skating (MotionLCM / GMD "skating ratio", joints 10 and 11):
 * a frame pair t, t+1 is in contact for a foot when the foot joint is below
 * 0.05 m in both frames; it skates when, in contact, its horizontal speed
 * |Δxz| · 20 exceeds 0.5 m/s.  *pairs += T-1; *skating += the pairs where
 * either foot skates.  (GMD additionally requires a 5-frame moving average
 * above 0.5 m/s; this count omits that, so it is the stricter one.)
 * joints (T, 22, 3). */
void synth_foot_skate(const float *joints, int T, long *skating, long *pairs);

/* Summary of a corpus run. */
typedef struct {
    long clips, rows;
    int version, n_families;
    long per_family[SYN_N_FAMILIES];
    long skate_pairs, skate_frames;
    double min_height, max_height; /* body statures */
    double seconds;
    int threads;
} synth_summary;

/* Write a HumanML3D-format corpus of `count` clips into out_dir (created;
 * must not exist or be empty): new_joint_vecs/NAME.npy (T-1, 263) raw
 * features, new_joints/NAME.npy (T-1, 22, 3) = recover_from_ric of those
 * features, as HumanML3D makes its new_joints (the synthesized joints after
 * floor / origin / +z facing, up to HumanML3D's small global yaw from its
 * smoothed facing; see tests/test_synth.c), texts/NAME.txt (3 captions "caption#w/POS ...#0.0#0.0"),
 * train/val/test/all.txt (80/5/15 after a seeded shuffle), Mean.npy and
 * Std.npy (263,) as HumanML3D's notebook computes them (mean per feature;
 * std averaged within the groups root yaw, root xz velocity, root y, ric,
 * rot, vel, feet).  The corpus is built in out_dir.tmp.<pid> and renamed into
 * place at the end, so an error leaves nothing.  threads <= 0: 2.  version:
 * the family set (SYNTH_V1, SYNTH_V2; anything else is an error). */
int synth_corpus(const char *out_dir, long count, uint64_t seed, int version, int threads, synth_summary *sum);

/* Write a clip as BVH (pelvis root with 6 channels, 3 rotation channels
 * Zrotation Xrotation Yrotation per joint, offsets in centimetres, frame
 * time 0.05).  Joint names: SMPL's (Pelvis, L_Hip, ...). */
int synth_write_bvh(const char *path, const synth_clip *c);

#endif
