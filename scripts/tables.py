"""samples.csv, qc.csv, Tables 3, 4 and 5 (CSV and Markdown)."""

from cavrheo import tables
from cavrheo.contract import TABLE3_QUANTITIES, TABLE4_QUANTITIES
from cavrheo.io import manifest_paths, open_log, read_json, write_csv, write_text

log = open_log(snakemake.log[0], "tables")
jobs = [manifest_paths(path) for path in snakemake.input.summary]  # each summary job's files
summaries = [read_json(files["summary"]) for files in jobs]
mechanics = [read_json(path) for path in snakemake.input.mechanics]
rheometry = [read_json(files["rheometry"]) for files in jobs]
samples = tables.samples_table(summaries, mechanics, rheometry)
t3, t4, t5 = tables.table3(samples), tables.table4(samples), tables.table5(samples)
write_csv(snakemake.output.samples, samples)
write_csv(snakemake.output.qc, tables.qc_table(samples))
write_csv(snakemake.output.table3, t3)
write_csv(snakemake.output.table4, t4)
write_csv(snakemake.output.table5, t5)
markdown = tables.to_markdown(
    t3, title="Table 3: failure and bubble dynamics", quantities=TABLE3_QUANTITIES
)
markdown += "\n" + tables.to_markdown(
    t4, title="Table 4: growth-law constants", quantities=TABLE4_QUANTITIES
)
markdown += "\n" + tables.to_markdown(
    t5, title="Table 5: cavitation rheometry", quantities=tables.TABLE5_QUANTITIES
)
write_text(snakemake.output.markdown, markdown)
counts = samples["status"].value_counts().to_dict()
log.info("%d samples: %s", len(samples), counts)
