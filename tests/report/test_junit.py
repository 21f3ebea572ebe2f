"""JUnit XML that a standard parser reads, with counts that match the table."""

import json
import xml.etree.ElementTree as ET

from hil.report.junit import junit_xml
from hil.report.suite_file import parse_suite


def test_the_junit_file_parses_and_its_counts_match_the_totals(smoke_cli_run):
    root = ET.parse(smoke_cli_run.junit_path).getroot()
    totals = json.loads(smoke_cli_run.json_path.read_text())["totals"]
    assert root.tag == "testsuites"
    assert int(root.get("tests")) == totals["runs"] == len(list(root.iter("testcase")))
    failures = int(root.get("failures"))
    assert failures == totals["runs"] - totals["inside_target"] - totals["errors"]
    assert int(root.get("errors")) == totals["errors"]
    names = [case.get("name") for case in root.iter("testcase")]
    assert names == ["static-seed1", "static-seed2", "linear-seed1", "linear-seed2"]
    case = next(root.iter("testcase"))
    props = {p.get("name"): p.get("value") for p in case.iter("property")}
    assert len(props["digest"]) == 64
    assert float(props["deviation_m"]) < 0.3


def test_a_miss_is_a_failure_and_a_crash_is_an_error(landing, run_error):
    suite = parse_suite('scenarios = ["static", "linear"]\nseeds = 2\n')
    records = [
        landing("static", 1),
        landing("static", 2, inside=False, deviation=0.42),
        landing("linear", 1, landed=False, time_s=75.0),
        run_error("linear", 2, "ValueError: <bad> & worse"),
    ]
    root = ET.fromstring(junit_xml(suite, records, 12.5))
    assert (root.get("tests"), root.get("failures"), root.get("errors")) == ("4", "2", "1")
    suites = root.findall("testsuite")
    assert [s.get("name") for s in suites] == ["suite.static", "suite.linear"]
    assert [(s.get("failures"), s.get("errors")) for s in suites] == [("1", "0"), ("1", "1")]
    cases = {c.get("name"): c for c in root.iter("testcase")}
    assert cases["static-seed1"].find("failure") is None
    assert "42.0 cm" in cases["static-seed2"].find("failure").get("message")
    assert "did not land within 75.0 s" in cases["linear-seed1"].find("failure").get("message")
    error = cases["linear-seed2"].find("error")
    assert error.get("message") == "ValueError: <bad> & worse"
    assert "Traceback" in error.text
