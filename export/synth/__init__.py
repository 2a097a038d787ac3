"""Synthetic BOP datasets rendered from meshes, headless on the CPU (``bislim6d synth``).

Modules: ``objects`` (meshes and models_info), ``geometry`` (projection from K, view
sampling), ``primitives`` (distractor meshes), ``scene`` (random multi-object scenes),
``renderer`` (moderngl/EGL rasteriser with a z-buffer), ``lighting``, ``backgrounds``,
``compositing`` (background, camera noise, blur), ``annotate`` (masks -> scene_gt_info),
``writer`` (BOP layout, atomic chunked output), ``pipeline`` (worker pool, resume), ``cli``.
"""
