# SMO-6DPose (paper 003) for the 8 LM-O objects: DenseNet with MHSA (from scratch),
# BiFPN, MHSA / iterative-refinement subnetworks.
# Issue 19's row of this network: the data, windows, batch and optimiser of
# configs/lmo_lite0_n.yaml, and its CPU budget (32 epochs, 75 CPU min, 1 thread): one
# epoch of this network takes about 58 CPU s here, so 80 epochs. Run 2026-12-18 as
#   bislim6d train configs/lmo_smo_n.yaml --no-val --out runs/train/lmo_smo_n
# (87.2 CPU min with other work on the machine) and scored once on val_blocks
# (benchmarks/results/direct_pose.md).
name: lmo_smo_n
network: smo
size: n
backbone: densenet
input_size: [480, 640]      # (H, W): 640x480 images at scale 1
crop_size: [320, 320]       # training windows at that scale, around a random object
class_names: [ape, can, cat, driller, duck, eggbox, glue, holepuncher]
obj_ids: [1, 5, 6, 8, 9, 10, 11, 12]
data:
  train:
    - {root: ../../data_synth/lmo_table, weight: 0.5}
    - {root: ../../shared/data/lmo, split: test, split_file: ../../shared/data/lmo/splits/train_blocks.txt, weight: 0.5}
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
  epochs: 80
  epoch_size: 512
  batch_size: 8
  optimizer: adamw
  lr: 0.001
  freeze_blocks: 0           # DenseNet is trained from scratch: nothing to hold still
  warmup_epochs: 1
  ema_decay: 0.999
  workers: 1
  threads: 1
  val_every: 4
out: runs/train
