"""Synthetic captures with ground truth: a body of capsules and ellipsoids on a skeleton with the
15 standard joints, procedural and BVH motions, a ring of cameras, a textured room with a soft
floor shadow, an exact ray-cast renderer, and the writer of a complete capture folder.

Entry point: :func:`hullmocap.synth.generate.generate_capture`.
"""
