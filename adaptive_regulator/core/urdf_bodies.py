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
The rigid bodies of a URDF's links (yourdfpy objects), for the model and the plant engine.

A link that hangs off the base-tip chain (a hand, a flange, fingers) rides with
the chain link it hangs from, its joints at 0: fixed ones are rigid, and the
sim's default velocity motors hold the others at their start, 0
(docs/urdf_arms.md#gravity).
"""

import numpy as np


def transform(origin):
    """Return a URDF origin as a 4x4 pose (the identity for none)."""
    return np.eye(4) if origin is None else np.asarray(origin, dtype=float)


def inertial(link):
    """Return (mass, com, inertia about the com in the link's axes) of a yourdfpy link."""
    body = link.inertial
    if body is None:
        return 0.0, np.zeros(3), np.zeros((3, 3))
    origin = transform(body.origin)
    tensor = np.zeros((3, 3)) if body.inertia is None else np.asarray(body.inertia)
    return float(body.mass), origin[:3, 3], origin[:3, :3] @ tensor @ origin[:3, :3].T


def merge(bodies):
    """Return the (mass, com, inertia about the com) of rigidly joined bodies in one frame."""
    mass = sum(m for m, _, _ in bodies)
    if mass <= 0:
        return 0.0, np.zeros(3), sum(i for _, _, i in bodies)
    com = sum(m * c for m, c, _ in bodies) / mass
    inertia = np.zeros((3, 3))
    for m, c, i in bodies:
        d = c - com
        inertia += i + m * (d @ d * np.eye(3) - np.outer(d, d))
    return mass, com, inertia


def riders(robot, link, chain_links):
    """Return the bodies of the links hanging from ``link`` off the chain, in ``link``'s frame."""
    links = {item.name: item for item in robot.links}
    out, stack = [], [(link, np.eye(4))]
    while stack:
        parent, pose = stack.pop()
        for joint in robot.joints:
            if joint.parent != parent or joint.child in chain_links:
                continue
            child_pose = pose @ transform(joint.origin)
            m, c, i = inertial(links[joint.child])
            rot = child_pose[:3, :3]
            out.append((m, rot @ c + child_pose[:3, 3], rot @ i @ rot.T))
            stack.append((joint.child, child_pose))
    return out


def chain_body(robot, link, chain_links):
    """Return (mass, com, inertia) of chain link ``link`` with the links that ride on it."""
    links = {item.name: item for item in robot.links}
    return merge([inertial(links[link]), *riders(robot, link, chain_links)])
