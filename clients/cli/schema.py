"""``axiscal schema --out DIR``."""

from pathlib import Path

import click


@click.command()
@click.option("--out", "out", type=click.Path(file_okay=False, path_type=Path), default=Path("schemas/json"), show_default=True, help="Directory for the *.schema.json files.")
def schema(out: Path) -> None:
    """Write one JSON Schema file per bus message (for non-Python clients)."""
    from axiscal.schemas import export

    try:
        paths = export.write(out)
    except OSError as exc:
        raise click.ClickException(f"cannot write schemas to {out}: {exc.strerror or exc}") from None
    for p in paths:
        click.echo(str(p))
