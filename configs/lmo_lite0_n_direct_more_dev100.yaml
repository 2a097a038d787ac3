# A longer last stage with fresh renders (issue 18; the card's next step: "every longer
# stage paid"). Starts from the shipped recipe's fp32 file, the ONNX weights loaded back
# into the network (export/onnx_import.py), because its checkpoint is gone:
#   mkdir -p runs/init && git show b2aa8cf:models/bislim6d_lmo_lite0.onnx \
#       > runs/init/bislim6d_lmo_lite0_b2aa8cf.onnx
# (configs/lmo_lite0_n_direct_long.yaml then _qat: 136 epochs, scored 22.1 fp32 / 21.1 INT8
# ADD(-S) on val_blocks). 40 more fp32 epochs, warm-up + cosine from lr 3e-4 as the long
# stage, on the renders of that chain plus 2400 new ones of seed 1:
#   bislim6d synth ../shared/data/lmo/models ../data_synth/lmo_table_s1 --n 2400 --seed 1 \
#       --camera ../shared/data/lmo/camera.json --backgrounds ../shared/data/backgrounds --scene tabletop
# then a 6-epoch QAT stage (configs/lmo_lite0_n_direct_more_qat_dev100.yaml) as the recipe's.
# The _dev100 twin: the same, with the 50 val_blocks frames beside train_blocks in the
# data (real frames 0.25 + 0.25 of each batch, as the shipped dev100 pair).
# Fixed before any of the four runs (this file, _qat, and their _dev100 twins) was scored:
# no validation while training; the last epoch of the _qat run exported in fp32 and INT8
# (--int8 --calib TRAIN_BLOCKS_DIR --calib-count 50, MinMax); both files scored once on
# val_blocks with --pose fused --max-per-class 1 (and once with --refine region). Decision
# rule: if that INT8 file scores at least 22.6 ADD(-S) (the shipped recipe's 21.1 + 1.5),
# the _qat_dev100 pair (the same two stages with the val_blocks frames in them; not scored
# on val_blocks) replaces the shipped files; otherwise nothing ships.
# Run: bislim6d train configs/lmo_lite0_n_direct_more_dev100.yaml --no-val --out runs/train/lmo_lite0_n_direct_more_dev100
name: lmo_lite0_n_direct_more_dev100
network: bislim
size: n
backbone: efficientnet-lite0
input_size: [480, 640]      # (H, W): 640x480 images at scale 1
crop_size: [320, 320]       # training windows at that scale, around a random object
class_names: [ape, can, cat, driller, duck, eggbox, glue, holepuncher]
obj_ids: [1, 5, 6, 8, 9, 10, 11, 12]
data:
  train:
    - {root: ../../data_synth/lmo_table, weight: 0.25}
    - {root: ../../data_synth/lmo_table_s1, weight: 0.25}
    - {root: ../../shared/data/lmo, split: test, split_file: ../../shared/data/lmo/splits/train_blocks.txt, weight: 0.25}
    - {root: ../../shared/data/lmo, split: test, split_file: ../../shared/data/lmo/splits/val_blocks.txt, weight: 0.25}
  val: {root: ../../shared/data/lmo, split: test, split_file: ../../shared/data/lmo/splits/val_blocks.txt}
  occluders: ../../shared/data/backgrounds
  min_visib: 0.1
augment:
  rotation_deg: 15
  tilt_deg: 8
  scale: [0.75, 1.35]
  shift: 0.15
loss:
  kind: ploss
schedule:
  epochs: 40
  epoch_size: 512
  batch_size: 8
  optimizer: adamw
  lr: 0.0003
  freeze_blocks: 6
  warmup_epochs: 1
  ema_decay: 0.999
  workers: 1
  threads: 1
  val_every: 4
out: runs/train
init: ../runs/init/bislim6d_lmo_lite0_b2aa8cf.onnx
direct_pose: true
