"""`dspstudio demo`: the built-in product is imported with the labels its names carry."""

import json


def test_demo_imports_the_labelled_belt_drive(cli):
    out = cli("demo").stdout
    assert "imported demo" in out or "re-imported demo" in out
    rows = {r["name"]: r for r in json.loads(cli("parts", "-p", "demo", "--json").stdout)}
    assert len(rows) >= 25
    belt = next(r for n, r in rows.items() if "belt" in n)
    assert belt["task"] == "manual" and belt["flexible"]
    motor = next(r for n, r in rows.items() if n.split("_")[1] == "motor")
    assert motor["task"] == "manual" and motor["value"]
    spacers_washers = [r for n, r in rows.items() if "spacer" in n or "washer" in n]
    assert spacers_washers and all(r["ignore"] for r in spacers_washers)
    (base,) = [r for r in rows.values() if r["base"]]
    assert "baseplate" in base["name"]
    screws = [r for n, r in rows.items() if "screw" in n]
    assert len(screws) >= 4 and all(r["task"] == "screw" for r in screws)
    assert any(r["task"] == "nut" for r in rows.values())
    # A second run replaces the product instead of failing.
    assert "re-imported demo" in cli("demo").stdout
