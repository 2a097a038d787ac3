"""Synthetic BOP datasets rendered from meshes, headless on the CPU (``bislim6d synth``).

Modules: ``objects`` (meshes and models_info), ``geometry`` (projection from K, view
sampling), ``primitives`` (distractor and table meshes), ``scene`` (``float`` scenes:
objects floating in front of a photo), ``placement`` (resting on a plane, footprints),
``tabletop`` (``tabletop`` scenes: objects and distractors on a table, camera on the
upper hemisphere), ``textures`` (photo and procedural surface textures), ``renderer``
(moderngl/EGL rasteriser with a z-buffer and shadow maps) with its ``shaders``,
``lighting``, ``backgrounds``, ``compositing`` (background, camera noise, blur),
``annotate`` (masks -> scene_gt_info), ``writer`` (BOP layout, atomic chunked output),
``pipeline`` (worker pool, resume), ``cli``.
"""
