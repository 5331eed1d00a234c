"""``vairdata forecast``: look at a forecast file before flying with it.

``vairdata forecast info FILE`` says what is in it (format, variables, region, valid
times, levels); ``vairdata forecast sample FILE --lat --lon --alt [--time]`` prints the
wind, temperature and pressure the estimator would take from it at those points.
``FILE`` may be ``none`` (the standard atmosphere with zero wind).
"""

from __future__ import annotations

import json
from typing import Any

import click
import numpy as np

from vairdata.errors import InputError


def _floats(text: str, name: str) -> np.ndarray:
    try:
        values = np.array([float(x) for x in text.split(",") if x.strip()], dtype=float)
    except ValueError:
        raise InputError(f"not a number or comma-separated list of numbers: {text!r}", field=name) from None
    if values.size == 0 or not np.all(np.isfinite(values)):
        raise InputError(f"needs finite numbers, got {text!r}", field=name)
    return values


def _times(text: str) -> np.ndarray:
    import pandas as pd

    out = []
    for item in (x.strip() for x in text.split(",")):
        if not item:
            continue
        try:
            ts = pd.Timestamp(item)
        except (ValueError, TypeError):
            raise InputError(f"not an ISO 8601 time: {item!r}", field="time") from None
        if ts is pd.NaT:
            raise InputError(f"not an ISO 8601 time: {item!r}", field="time")
        if ts.tzinfo is not None:
            ts = ts.tz_convert("UTC").tz_localize(None)
        out.append(ts.to_datetime64())
    if not out:
        raise InputError("no time given", field="time")
    return np.array(out, dtype="datetime64[ns]")


def _member(text: str | None) -> int | str | None:
    if text is None:
        return None
    if text.lstrip("-").isdigit():
        return int(text)
    if text in ("mean", "spread"):
        return text
    raise InputError(f"--member must be a number, 'mean' or 'spread', got {text!r}", field="member")


def _open(file: str, member: str | None = None) -> Any:
    import warnings

    from vairdata.cli import _checks
    from vairdata.io.forecast import open_forecast

    _checks.input_file(file)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # logged as well; printed once by logging
        return open_forecast(None if file.lower() == "none" else file, member=_member(member))


_MEMBER_HELP = "Ensemble GRIB: a member number, 'mean' (default) or 'spread' (docs/forecast.md)."


@click.group(name="forecast")
def forecast() -> None:
    """Inspect and sample forecast files (GRIB1/2, ERA5 NetCDF, soundings, 'none').

    \b
    Examples:
      vairdata forecast info run1/forecast.grib2
      vairdata forecast sample run1/forecast.grib2 --lat 40.6 --lon 8.9 \\
          --alt 0,5000,10000,20000 --time 2007-02-24T10:00Z
    """


def _format_info(info: dict[str, Any]) -> str:
    if info.get("format") == "none":
        return f"no forecast: {info['description']}\nwind error model: {info['wind_error_model']}"
    lat, lon = info["latitude"], info["longitude"]
    times = info["valid_times"]
    lines = [
        f"file:       {info['source']}",
        f"format:     {info['format']}",
        f"variables:  {info.get('variables', '')}",
    ]
    if info.get("members") is not None:
        lines.append(f"members:    {info['members']} (grid {info.get('grid_type', '')})")
    if info["format"] == "sounding":
        lines.append(f"site:       lat {lat['first']:g}, lon {lon['first']:g} (uniform in space and time)")
    else:

        def axis(d: dict[str, Any], unit: str) -> str:
            step = f", step {d['step']:g}" if "step" in d else ""
            return f"{d['first']:g} .. {d['last']:g} {unit} ({d['count']} points{step})"

        lines.append(f"latitude:   {axis(lat, 'deg')}")
        wrap = ", global" if info.get("global_in_longitude") else ""
        lines.append(f"longitude:  {axis(lon, 'deg')}{wrap}")
        step = info.get("time_step_s")
        step_text = f", every {step / 3600:g} h" if step else ""
        span = times[0] if len(times) == 1 else f"{times[0]} .. {times[-1]}"
        lines.append(f"valid time: {span} ({len(times)} times{step_text})")
        if info.get("time_tolerance_s"):
            lines.append(f"            used within +/- {info['time_tolerance_s'] / 3600:g} h")
    levels = info["levels_hpa"]
    z0, z1 = info["geopotential_height_range_m"]
    lines.append(
        f"levels:     {len(levels)} isobaric, {levels[0]:g} .. {levels[-1]:g} hPa ({z0:.0f} .. {z1:.0f} gpm)"
    )
    if len(levels) <= 40:
        lines.append("            " + " ".join(f"{x:g}" for x in levels))
    return "\n".join(lines)


@forecast.command("info")
@click.argument("file")
@click.option("--json", "as_json", is_flag=True, help="Print JSON instead of text.")
@click.option("--member", default=None, help=_MEMBER_HELP)
def info(file: str, as_json: bool, member: str | None) -> None:
    """What FILE holds: format, variables, region, valid times and levels.

    \b
    Examples:
      vairdata forecast info run1/forecast.grib2
      vairdata forecast info era5.nc --json
    """
    field = _open(file, member)
    data = field.info()
    if as_json:
        click.echo(json.dumps(data, indent=2, default=str))
    else:
        click.echo(_format_info(data))


@forecast.command("sample")
@click.argument("file")
@click.option("--lat", required=True, help="Latitude, deg (or a comma-separated list).")
@click.option("--lon", required=True, help="Longitude, deg (any convention; or a list).")
@click.option("--alt", required=True, help="Geometric height above MSL, m (or a list).")
@click.option(
    "--time",
    "time_text",
    default=None,
    help="UTC time, ISO 8601 (or a list); default: the forecast's first valid time.",
)
@click.option("--json", "as_json", is_flag=True, help="Print JSON instead of a table.")
@click.option("--member", default=None, help=_MEMBER_HELP)
def sample(
    file: str, lat: str, lon: str, alt: str, time_text: str | None, as_json: bool, member: str | None
) -> None:
    """Wind, temperature and pressure from FILE at the given points.

    Lists are broadcast against each other (one value or the same length).

    \b
    Examples:
      vairdata forecast sample run1/forecast.grib2 --lat 39.95 --lon 9.7 --alt 20000 \\
          --time 2007-02-24T10:00:00Z
      vairdata forecast sample era5.nc --lat 40 --lon 9.7 --alt 5000,10000,15000 --json
    """
    field = _open(file, member)
    lat_v, lon_v, alt_v = _floats(lat, "lat"), _floats(lon, "lon"), _floats(alt, "alt")
    if time_text is None:
        info_data = field.info()
        first = info_data.get("valid_times", [None])[0]
        if first is None or info_data.get("format") == "sounding":
            first = "2000-01-01T00:00:00Z"
        t_v = _times(first)
    else:
        t_v = _times(time_text)
    try:
        t_b, lat_b, lon_b, alt_b = np.broadcast_arrays(t_v, lat_v, lon_v, alt_v)
    except ValueError:
        raise InputError(
            "--time, --lat, --lon and --alt lists must have one value or the same length"
        ) from None
    s = field.sample(t_b, lat_b, lon_b, alt_b)
    speed = np.hypot(s.wind_n, s.wind_e)
    # where it blows from (meteorological), 0 when calm
    direction = np.where(speed > 1e-9, np.mod(np.rad2deg(np.arctan2(-s.wind_e, -s.wind_n)), 360.0), 0.0)
    rows = []
    for i in range(t_b.size):
        rows.append(
            {
                "time": str(t_b[i].astype("datetime64[s]")) + "Z",
                "lat": float(lat_b[i]),
                "lon": float(lon_b[i]),
                "alt": float(alt_b[i]),
                "wind_n": float(s.wind_n[i]),
                "wind_e": float(s.wind_e[i]),
                "wind_speed": float(speed[i]),
                "wind_from_deg": float(direction[i]),
                "temperature": float(s.temperature[i]),
                "pressure": float(s.pressure[i]),
                "dwind_n_dalt": float(s.dwind_n_dalt[i]),
                "dwind_e_dalt": float(s.dwind_e_dalt[i]),
                "dtemperature_dalt": float(s.dtemperature_dalt[i]),
                "dpressure_dalt": float(s.dpressure_dalt[i]),
            }
        )
    if as_json:
        click.echo(json.dumps(rows, indent=2))
        return
    header = (
        f"{'time (UTC)':<21}{'lat':>9}{'lon':>10}{'alt m':>9}{'wind_n':>9}{'wind_e':>9}"
        f"{'speed':>8}{'from':>6}{'T K':>9}{'p Pa':>11}"
    )
    click.echo(header)
    for r in rows:
        click.echo(
            f"{r['time']:<21}{r['lat']:>9.4f}{r['lon']:>10.4f}{r['alt']:>9.0f}{r['wind_n']:>9.2f}"
            f"{r['wind_e']:>9.2f}{r['wind_speed']:>8.2f}{r['wind_from_deg']:>6.0f}{r['temperature']:>9.2f}"
            f"{r['pressure']:>11.1f}"
        )


def forecast_request(flight: Any, margin_deg: float | None = None) -> dict[str, Any]:
    """What to download for a flight: area, pressure levels and valid times.

    The area is the flight's extent plus ``CROP_MARGIN_DEG`` (what ``estimate`` reads),
    rounded outwards to the 0.25 deg grid; the levels are the ERA5 levels from the one
    below the flight's lowest point to the one above its highest (US 1976 pressures, plus
    one more level on each side for a warmer or colder day); the times are the whole
    hours bracketing the flight (ERA5 is hourly).
    """
    import math

    from vairdata.atmosphere.standard import standard_atmosphere
    from vairdata.io.forecast import CROP_MARGIN_DEG, ERA5_LEVELS_HPA, flight_extent

    ext = flight_extent(flight)
    lat_s, lat_n, lon_w, lon_e = ext.region(CROP_MARGIN_DEG if margin_deg is None else margin_deg)
    step = 0.25
    area = {
        "north": min(90.0, math.ceil(lat_n / step) * step),
        "south": max(-90.0, math.floor(lat_s / step) * step),
        "west": math.floor(lon_w / step) * step,
        "east": math.ceil(lon_e / step) * step,
    }
    if area["east"] - area["west"] >= 360.0:
        area["west"], area["east"] = 0.0, 360.0 - step
    p_low = float(standard_atmosphere(ext.alt_min).pressure) / 100.0
    p_high = float(standard_atmosphere(ext.alt_max).pressure) / 100.0
    levels = sorted(ERA5_LEVELS_HPA, reverse=True)  # 1000 .. 1
    below = [i for i, p in enumerate(levels) if p >= p_low]
    above = [i for i, p in enumerate(levels) if p <= p_high]
    i0 = max((below[-1] if below else 0) - 1, 0)
    i1 = min((above[0] if above else len(levels) - 1) + 1, len(levels) - 1)
    hour = np.timedelta64(1, "h")
    t0 = ext.time_start.astype("datetime64[h]")
    t1 = ext.time_end.astype("datetime64[h]")
    if t1 < ext.time_end:
        t1 = t1 + hour
    times = [str(t) for t in np.arange(t0, t1 + hour, hour)]
    return {"area": area, "levels_hpa": [float(x) for x in levels[i0 : i1 + 1]], "times": times}


def _format_request(req: dict[str, Any]) -> str:
    a = req["area"]
    levels = [f"{p:g}" for p in req["levels_hpa"]]
    dates = sorted({t[:10] for t in req["times"]})
    hours = sorted({t[11:13] + ":00" for t in req["times"]})
    area = f"[{a['north']:g}, {a['west']:g}, {a['south']:g}, {a['east']:g}]"
    cds = "\n".join([
        "# ERA5 from the Climate Data Store (pip install cdsapi; an account and ~/.cdsapirc)",
        "import cdsapi",
        "",
        "cdsapi.Client().retrieve(",
        '    "reanalysis-era5-pressure-levels",',
        "    {",
        '        "product_type": ["reanalysis"],',
        '        "variable": ["geopotential", "temperature", "u_component_of_wind", "v_component_of_wind"],',
        f'        "pressure_level": {levels!r},'.replace("'", '"'),
        f'        "date": {dates!r},'.replace("'", '"'),
        f'        "time": {hours!r},'.replace("'", '"'),
        f'        "area": {area},  # north, west, south, east',
        '        "grid": [0.25, 0.25],',
        '        "data_format": "grib",',
        "    },",
        '    "era5.grib",',
        ")",
    ])
    mars = "\n".join([
        "# The same from MARS (ECMWF's archive; for an IFS forecast use class=od, stream=oper,",
        "# type=fc, the run's date/time and step=...; always levtype=pl and a regular grid)",
        "retrieve,",
        "    class    = ea,",
        "    expver   = 1,",
        "    stream   = oper,",
        "    type     = an,",
        "    levtype  = pl,",
        f"    levelist = {'/'.join(levels)},",
        "    param    = 129/130/131/132,",
        f"    date     = {'/'.join(d.replace('-', '') for d in dates)},",
        f"    time     = {'/'.join(h.replace(':', '') for h in hours)},",
        f"    area     = {a['north']:g}/{a['west']:g}/{a['south']:g}/{a['east']:g},",
        "    grid     = 0.25/0.25,",
        "    target   = \"era5.grib\"",
    ])
    return cds + "\n\n" + mars


@forecast.command("request")
@click.argument("flight", type=click.Path(dir_okay=False))
@click.option("--json", "as_json", is_flag=True, help="Print the area, levels and times as JSON.")
@click.option("--t0", default=None, help="UTC origin of the time column of a CSV/Parquet log (ISO 8601).")
def request(flight: str, as_json: bool, t0: str | None) -> None:
    """Print what to download for FLIGHT: a CDS API request (ERA5) and a MARS request.

    The area (the flight's extent plus 0.5 deg, on the 0.25 deg grid), the pressure
    levels and the hours are exactly what `vairdata estimate` reads. Nothing is
    downloaded.

    \b
    Examples:
      vairdata forecast request run1/flight.nc
      vairdata forecast request run1/flight.nc --json
    """
    from vairdata.io.flight_log import read_flight_log

    req = forecast_request(read_flight_log(flight, t0=t0))
    if as_json:
        click.echo(json.dumps(req, indent=2))
    else:
        click.echo(_format_request(req))
