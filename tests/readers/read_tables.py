"""Opens the analyze stage's Parquet tables with Python Polars and with pyarrow and prints, as JSON,
per table: the columns and dtypes each library sees, the row count, the columns whose row groups lack
statistics or min/max (pyarrow's view of the file's metadata), and the all-null columns. Used by tests/tables.rs."""

import json
import sys
from pathlib import Path

import polars as pl
import pyarrow.parquet as pq


def main(folder):
    out = {}
    for path in sorted(Path(folder).glob("*.parquet")):
        df = pl.read_parquet(path)
        table = pq.read_table(path)
        meta = pq.ParquetFile(path).metadata
        # Columns of a row group without statistics, and without min/max (all-null columns have none).
        no_stats, no_min_max = set(), set()
        for g in range(meta.num_row_groups):
            for c in range(meta.num_columns):
                col = meta.row_group(g).column(c)
                if col.statistics is None:
                    no_stats.add(col.path_in_schema)
                elif not col.statistics.has_min_max:
                    no_min_max.add(col.path_in_schema)
        out[path.name] = {
            "polars": {name: str(dtype) for name, dtype in df.schema.items()},
            "pyarrow": {f.name: str(f.type) for f in table.schema},
            "rows": df.height,
            "pyarrow_rows": table.num_rows,
            "no_statistics": sorted(no_stats),
            "no_min_max": sorted(no_min_max),
            "all_null": sorted(c for c in df.columns if df[c].null_count() == df.height),
            "first": df.head(1).to_dicts()[0] if df.height else None,
            "metadata": {
                k.decode(): v.decode() for k, v in (meta.metadata or {}).items() if k.startswith(b"agglo:")
            },
        }
    json.dump(out, sys.stdout, default=str)


if __name__ == "__main__":
    main(sys.argv[1])
