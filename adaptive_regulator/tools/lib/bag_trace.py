# Copyright 2026 The adaptive_regulator developers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
A recorded run read back as a trace: one sample per joint state, matched across topics.

One sample per joint state (t, q, qdot from its stamp): e and the estimates come
from the ~/state record carrying its stamp, tau from the command that record
answered, x from the newest pose stamped at or before it.  Samples missing a
piece are dropped.  The trace has the keys of the reference simulation's
(batch/loop.py reference_trace), so the same figures and plots serve both.
"""

from pathlib import Path

import numpy as np
from rosbags.highlevel import AnyReader

from .true_plant import true_terms
from ...core.regulator import Estimates, lyapunov
from ...nodes.topics import (answered_stamp, COMMANDS, JOINT_STATES, POSE, split_state,
                             stamp_ns, STATE, TYPESTORE)

STAMP_TOLERANCE = 1e-6  # [s] float t of a ~/state record vs the joint-state stamp
SEARCH_WINDOW = 100     # commands to look ahead for the one a record answered
FILMSTRIP = (0.0, 0.02, 0.08, 0.25, 1.0)   # instants of the filmstrip, as parts of the run


def read_topics(bag_path):
    """Return {topic: [(receive time [ns], message), ...]} for the four topics of a trace."""
    topics = (JOINT_STATES, COMMANDS, POSE, STATE)
    out = {t: [] for t in topics}
    with AnyReader([Path(bag_path)], default_typestore=TYPESTORE) as bag:
        conns = [c for c in bag.connections if c.topic in out]
        for conn, recv, raw in bag.messages(connections=conns):
            out[conn.topic].append((recv, bag.deserialize(raw, conn.msgtype)))
    missing = [t for t in topics if not out[t]]
    if missing:
        raise ValueError(f'{bag_path}: no messages on {", ".join(missing)}')
    return out


def _joint_order(msg, joints):
    names = list(msg.name)
    if not joints or not names:
        return slice(None)
    try:
        return [names.index(j) for j in joints]
    except ValueError:
        raise ValueError(f'joint states name {names}, expected {list(joints)}') from None


def _latest(records, key):
    """Return the records sorted by ``key``, keeping the last received of equal keys."""
    unique = {key(r): r for r in sorted(records, key=lambda r: r[0])}
    return [unique[k] for k in sorted(unique)]


def _nearest(values, targets):
    """Return, for each target, the index of the nearest of the sorted ``values``."""
    right = np.clip(np.searchsorted(values, targets), 0, len(values) - 1)
    left = np.maximum(right - 1, 0)
    return np.where(np.abs(values[left] - targets) < np.abs(values[right] - targets), left, right)


def _answers(records, commands):
    """
    Return, per ~/state record, the index of the command carrying its tau (-1: none).

    The controller publishes each command just before its record, so a walk
    along both pairs them.  Receive order across topics cannot: on a loaded
    machine a command can arrive before the joint state it answers.
    """
    found, start = [], 0
    for rec in records:
        tau = tuple(rec['tau'])
        i = next((i for i in range(start, min(start + SEARCH_WINDOW, len(commands)))
                  if commands[i] == tau), -1)
        found.append(i)
        start = start if i < 0 else i + 1
    return found


def answer_lags(stamps, efforts, commands):
    """
    Return, per joint state after the first, how many steps late its effort answered.

    State k + 1 carries the effort applied in step k, which should be the command
    answering state k: its lag is k minus the state that command names (0 when
    the pairing holds; the plant's lockstep makes it 0).  Commands are
    (data, answered stamp [ns]) pairs; a state whose effort matches no command
    that names its state is left out.  Identical commands (the zero safe command)
    are told apart by taking the smallest lag.
    """
    answered = {}
    for data, stamp in commands:
        if stamp is not None:
            answered.setdefault(tuple(data), []).append(stamp)
    lags = []
    for k in range(1, len(stamps)):
        step = stamps[k] - stamps[k - 1]
        candidates = answered.get(tuple(efforts[k]), [])
        if candidates and step > 0:
            lags.append(min((round((stamps[k - 1] - c) / step) for c in candidates), key=abs))
    return np.array(lags, dtype=int)


def skipped_states(stamps, answered):
    """
    Return how many joint states no command answers, between the first and last answered.

    ``answered`` holds the stamp [ns] each command names (None: names none).  States
    before the controller's first answer (a plant holding the arm until then) and after
    its last do not count.
    """
    named = {a for a in answered if a is not None}
    inside = [s for s in stamps if named and min(named) <= s <= max(named)]
    return int(sum(s not in named for s in inside))


def load_trace(bag_path, config, plant=None, joints=None):
    """
    Return the trace of a bag as the reference simulation builds it.

    ``joints`` orders q and qdot by name; with the true ``plant`` (a PlanarPlant,
    or a UrdfPlant of the controller's URDF: tools/truth.py) the trace also holds
    V, phi_true and phi_j_true, else 'V_unavailable' says why not.  A joint state
    re-published with the same stamp (the lockstep plant's state 0) counts once,
    as its last copy.
    'samples_dropped' counts the joint states left out for lack of a command,
    pose or state record; 'answer_lags' holds answer_lags() of every joint state, and
    'skipped_states' skipped_states().
    """
    msgs = read_topics(bag_path)
    js = _latest(msgs[JOINT_STATES], lambda r: stamp_ns(r[1].header.stamp))
    stamps = np.array([stamp_ns(m.header.stamp) for _, m in js])
    order = _joint_order(js[0][1], joints)
    q = np.array([np.asarray(m.position)[order] for _, m in js], dtype=float)
    qdot = np.array([np.asarray(m.velocity)[order] for _, m in js], dtype=float)

    poses = _latest(msgs[POSE], lambda r: stamp_ns(r[1].header.stamp))
    pose_idx = np.searchsorted([stamp_ns(m.header.stamp) for _, m in poses], stamps,
                               side='right') - 1
    pose_ok = pose_idx >= 0

    labels = msgs[STATE][0][1].layout.dim[0].label.split(',')
    records = [split_state(labels, m.data) for _, m in sorted(msgs[STATE], key=lambda r: r[0])]
    cmds = [tuple(m.data) for _, m in sorted(msgs[COMMANDS], key=lambda r: r[0])]
    for rec, i in zip(records, _answers(records, cmds)):
        rec['command'] = i
    unique = {r['t']: r for r in records}   # a re-published state: its last answer
    records = [unique[k] for k in sorted(unique)]
    rec_t = np.array([r['t'] for r in records])
    t = stamps * 1e-9
    near = _nearest(rec_t, t)
    rec_ok = (np.abs(rec_t[near] - t) <= STAMP_TOLERANCE) & \
        np.array([records[i]['command'] >= 0 for i in near])

    keep = np.flatnonzero(pose_ok & rec_ok)
    if keep.size == 0:
        raise ValueError(f'{bag_path}: no joint state has a command, pose and state record')
    m = config.model.m
    trace = {
        't': t[keep], 'q': q[keep], 'qdot': qdot[keep],
        'x': np.array([[p.x, p.y, p.z][:m] for p in
                       (poses[i][1].pose.position for i in pose_idx[keep])]),
        'tau': np.array([cmds[records[i]['command']] for i in near[keep]], dtype=float),
        'samples_dropped': int(len(js) - keep.size),
        'answer_lags': answer_lags(stamps, [tuple(m.effort) for _, m in js],
                                   [(tuple(m.data), answered_stamp(m)) for _, m in
                                    msgs[COMMANDS]]),
        'skipped_states': skipped_states(stamps, [answered_stamp(m) for _, m in msgs[COMMANDS]]),
    }
    for key in ('e', 'phi_hat', 'phi_j_hat'):
        trace[key] = np.array([records[i][key] for i in near[keep]], dtype=float)
    mass, phi, phi_j, why_not = true_terms(config, plant, trace['q'])
    if why_not:
        trace['V_unavailable'] = why_not
    else:
        trace['V'] = lyapunov(config, Estimates(trace['phi_hat'], trace['phi_j_hat']),
                              trace['q'], trace['qdot'], trace['x'], mass, phi, phi_j)
        trace['phi_true'], trace['phi_j_true'] = phi, phi_j
        trace['filmstrip'] = filmstrip(trace, config)
    return trace


def filmstrip(trace, config, fractions=FILMSTRIP):
    """
    Return the true and the believed arm at a few instants, for the plot.

    The believed arm is the chain of phi_j_hat (what the controller thinks the
    arm is), the true arm that of phi_j_true, both at the measured q.
    """
    model, t = config.model, trace['t']
    picks = np.searchsorted(t, t[0] + np.asarray(fractions) * (t[-1] - t[0])).clip(0, len(t) - 1)
    return {'t': t[picks], 'setpoint': config.setpoint,
            'true': [model.chain_points(trace['q'][i], trace['phi_j_true']) for i in picks],
            'believed': [model.chain_points(trace['q'][i], trace['phi_j_hat'][i])
                         for i in picks]}
