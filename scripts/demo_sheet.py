"""Write the demo's samples.tsv, materials.tsv and material curves."""

from pathlib import Path

import pandas as pd

from cavrheo.io import open_log
from cavrheo.synth import write_materials, write_sample_sheet

log = open_log(snakemake.log[0], "demo")
out_dir = Path(snakemake.output.samples).parent
table = pd.DataFrame(snakemake.params.rows)
write_sample_sheet(out_dir, table)
write_materials(out_dir, seed=snakemake.params.seed)
log.info("wrote %d sample rows and the material curves into %s", len(table), out_dir)
