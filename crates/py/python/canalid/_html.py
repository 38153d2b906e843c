"""Rich display in Jupyter: ``_repr_html_`` of the results, from their ``to_dict()``.

Plain HTML tables (no script, no style sheet beyond inline alignment), so that a notebook
shows the numbers a reader needs first: the model and its uncertainty, the ranked
candidates, the tuned controller and its margins.
"""

from html import escape


def _num(v, digits=6):
    if v is None:
        return "–"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, (int, float)):
        return escape(f"{v:.{digits}g}")
    return escape(str(v))


def _orders(o):
    return escape(" ".join(f"{k}={v}" for k, v in o.items() if v))


def _table(head, rows):
    th = "".join(f"<th>{escape(h)}</th>" for h in head)
    body = "".join(
        "<tr>" + "".join(f'<td style="text-align:right">{c}</td>' for c in r) + "</tr>"
        for r in rows
    )
    return f"<table><thead><tr>{th}</tr></thead><tbody>{body}</tbody></table>"


def model(d):
    """An identified model: structure, FIT, gain, stability, parameters with their sd."""
    fit = d.get("fit_percent", {})
    head = (
        f"<p><b>{escape(d['structure'].upper())} {_orders(d['orders'])}</b>, "
        f"Ts = {_num(d['sample_time_s'])} s: validation FIT {_num(fit.get('validation'), 4)} %, "
        f"estimation FIT {_num(fit.get('estimation'), 4)} %, static gain "
        f"{_num(d.get('static_gain'))}, {'stable' if d.get('stable') else 'not stable'}"
        f"{'' if d.get('admissible', True) else ', not admissible: ' + escape(str(d.get('inadmissible_reason')))}"
        "</p>"
    )
    rows = [(escape(p["name"]), _num(p["value"]), _num(p["std"], 3)) for p in d["parameters"]]
    warn = "".join(f"<li>{escape(w)}</li>" for w in d.get("warnings", []))
    return head + _table(["parameter", "value", "sd"], rows) + (f"<ul>{warn}</ul>" if warn else "")


def search(d, top=10):
    """A search: the best candidates in rank order, the chosen one marked."""
    best = d.get("best_rank")
    rows = []
    for c in d["candidates"][:top]:
        mark = "&#9664;" if c.get("rank") == best else ""
        rows.append((
            _num(c.get("rank")), escape(c["structure"]), _orders(c["orders"]),
            _num(c.get("fit_validation"), 4), _num(c.get("fit_estimation"), 4),
            _num(c.get("aicc"), 5), _num(c.get("admissible")), mark,
        ))
    n = len(d["candidates"])
    head = (f"<p><b>Search</b>: {n} candidates ranked by {escape(str(d.get('ranked_by')))}; "
            f"the chosen one is rank {_num(best)}.</p>")
    return head + _table(
        ["rank", "structure", "orders", "FIT val. %", "FIT est. %", "AICc", "admissible", ""],
        rows)


def pi_tuning(d):
    """A tuned PI: gains, crossover, step metrics and margins."""
    m = d.get("margins") or {}
    rows = [
        ("Kp", _num(d["kp"])), ("Ki (1/s)", _num(d["ki"])), ("crossover (rad/s)", _num(d["wc"])),
        ("settling time (s)", _num(d.get("settling_time_s"))),
        ("overshoot (%)", _num(d.get("overshoot_percent"), 4)),
        ("phase margin (deg)", _num(m.get("phase_margin_deg"), 4)),
        ("gain margin", _num(m.get("gain_margin"), 4)),
        ("delay margin (s)", _num(m.get("delay_margin_s"), 4)),
    ]
    return (f"<p><b>PI</b> {escape(d.get('controller', ''))}</p>"
            + _table(["", "value"], rows))
