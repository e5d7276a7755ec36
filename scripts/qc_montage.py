"""One QC frame per sample in a single montage for the report."""

from pathlib import Path

import cv2

from cavrheo import plots
from cavrheo.io import open_log, save_figure

log = open_log(snakemake.log[0], "qc_montage")
images, labels = [], []
for sample, folder in zip(snakemake.params.sample_ids, snakemake.input, strict=True):
    pictures = sorted(Path(folder).glob("*.png"))
    if not pictures:
        continue
    # The middle QC frame of the growth window shows the bubble best.
    image = cv2.imread(str(pictures[len(pictures) // 2]))
    images.append(image[:, :, ::-1])
    labels.append(sample)
save_figure(plots.montage(images, labels), snakemake.output[0])
log.info("montage of %d samples", len(images))
