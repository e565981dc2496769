"""Gateway config (loopback by default, remote only when the config says so), the CLI's
refusals, and the OpenAPI document (valid 3.1, every route, the msgspec schemas)."""

from __future__ import annotations

import subprocess

import pytest
from axiscal.clients.gateway import ConfigError, GatewayConfig, check_listen, load_config, openapi, parse_config
from axiscal.clients.gateway.routes import ROUTES
from tests.support.gateway import EXAMPLES, Gateway, auth, free_port
from tests.support.gateway import VIEWER
from tests.support.net import axiscal_cmd
from openapi_spec_validator import validate

TOKENS = {"0123456789abcdef0123": "operator"}


@pytest.mark.parametrize("listen", ["127.0.0.1:8080", "localhost:9000", "[::1]:8080", "127.0.0.5:1", "8080"])
def test_loopback_needs_nothing(listen):
    host, port = check_listen(GatewayConfig(listen=listen))
    assert port in (8080, 9000, 1)


@pytest.mark.parametrize("listen", ["0.0.0.0:8080", "192.168.1.20:8080", "[::]:8080", "cell-pc.local:8080"])
def test_non_loopback_is_refused_unless_allowed_and_tokens_set(listen):
    with pytest.raises(ConfigError, match="allow_remote"):
        check_listen(GatewayConfig(listen=listen, tokens=TOKENS))
    with pytest.raises(ConfigError, match="tokens"):
        check_listen(GatewayConfig(listen=listen, allow_remote=True))
    host, _ = check_listen(GatewayConfig(listen=listen, allow_remote=True, tokens=TOKENS))
    assert host


@pytest.mark.parametrize(
    ("data", "match"),
    [
        ({"tokens": {"short": "operator"}}, "at least 16"),
        ({"tokens": {"0123456789abcdef0123": "admin"}}, "tokens"),
        ({"listen": "nowhere"}, "host:port"),
        ({"listen": "127.0.0.1:99999"}, "out of range"),
        ({"connect": []}, "connect"),
        ({"heartbeat_s": 0}, "heartbeat_s"),
        ({"lisen": "127.0.0.1:1"}, "lisen"),
    ],
)
def test_config_mistakes_name_the_key(data, match):
    with pytest.raises(ConfigError, match=match):
        parse_config(data, "gw.toml")


def test_the_example_config_loads_and_is_loopback():
    cfg = load_config(EXAMPLES / "gateway.toml")
    assert set(cfg.tokens.values()) == {"operator", "viewer", "service"}
    host, _ = check_listen(cfg)
    assert host == "127.0.0.1" and not cfg.allow_remote


def _axiscal(*args: str, timeout: float = 20) -> subprocess.CompletedProcess:
    """``axiscal gateway ARGS`` up to its bad-input exit, in this process (tests.support.cli)."""
    from tests.support.cli import axiscal

    return axiscal("gateway", *args, timeout=timeout)


def test_cli_refuses_non_loopback_and_bad_files_with_exit_2(tmp_path):
    res = _axiscal("--listen", "0.0.0.0:8080")
    assert res.returncode == 2 and "allow_remote" in res.stderr and "Traceback" not in res.stderr
    res = _axiscal("--config", str(tmp_path / "missing.toml"))
    assert res.returncode == 2 and "no such gateway config" in res.stderr
    bad = tmp_path / "bad.toml"
    bad.write_text('listen = "127.0.0.1:1"\n[tokens]\n"abc" = "operator"\n')
    res = _axiscal("--config", str(bad))
    assert res.returncode == 2 and "at least 16" in res.stderr
    res = _axiscal("--cell", "bad/cell")
    assert res.returncode == 2 and "cell name" in res.stderr


def test_cli_serves_and_prints_a_session_token(tmp_path):
    """No tokens configured: the gateway makes one, prints it, and it works; others do not."""
    import time
    import urllib.error
    import urllib.request

    port = free_port()
    proc = subprocess.Popen(axiscal_cmd() + ["gateway", "--listen", f"127.0.0.1:{port}", "--connect", f"tcp/127.0.0.1:{free_port()}",
                                   "--log-level", "warning"], stderr=subprocess.PIPE, text=True)
    try:
        token = None
        deadline = time.monotonic() + 20
        while token is None and time.monotonic() < deadline:
            line = proc.stderr.readline()
            if "operator token for this run:" in line:
                token = line.rsplit(":", 1)[1].strip()
        assert token and len(token) >= 16
        req = urllib.request.Request(f"http://127.0.0.1:{port}/api/health", headers={"Authorization": f"Bearer {token}"})
        with urllib.request.urlopen(req, timeout=5) as r:
            assert r.status == 200
        with pytest.raises(urllib.error.HTTPError) as err:
            urllib.request.urlopen(f"http://127.0.0.1:{port}/api/health", timeout=5)
        assert err.value.code == 401
    finally:
        proc.terminate()
        proc.wait(60)  # a loaded machine: the gateway closes its Zenoh session first
    assert proc.returncode == 0


def test_openapi_is_valid_and_documents_every_route():
    doc = openapi()
    validate(doc)  # OpenAPI 3.1 (JSON Schema 2020-12) document
    for r in ROUTES:
        op = doc["paths"][r.path][r.method.lower()]
        assert op["responses"], r.path
        if r.permission is not None:
            assert "401" in op["responses"]
        if r.permission == "control":
            assert "403" in op["responses"]
    submit = doc["paths"]["/api/jobs"]["post"]
    assert submit["responses"]["422"]["content"]["application/json"]["schema"] == {"$ref": "#/components/schemas/HttpError"}
    body = submit["requestBody"]["content"]["application/json"]["schema"]["anyOf"]
    assert {"$ref": "#/components/schemas/JobRequest"} in body and {"$ref": "#/components/schemas/IsoTestJob"} in body
    # the components are the bus Structs' schemas as schemas/json has them (msgspec's, described the same way)
    from axiscal.schemas import JobInfo
    from axiscal.schemas.export import described

    _, components = described([JobInfo], ref_template="#/components/schemas/{name}")
    assert doc["components"]["schemas"]["JobInfo"] == components["JobInfo"]
    assert set(doc["paths"]["/api/events"]["get"]["responses"]["200"]["x-events"]) >= {"start", "point", "stop", "result", "axis-state"}


async def test_openapi_is_served_without_a_token(gateway):
    async with gateway.http.get("/api/openapi.json") as r:
        assert r.status == 200
        doc = await r.json()
    validate(doc)
    async with gateway.http.get("/api/health", headers=auth(VIEWER)) as r:
        assert (await r.json())["gateway_version"] == doc["info"]["version"]


async def test_the_figures_names_are_served_from_the_one_table(gateway):
    from axiscal.schemas.metrics import catalogue

    async with gateway.http.get("/api/metrics") as r:
        assert r.status == 200
        assert await r.json() == catalogue()


async def test_viewer_page_and_static_files_are_served(sim_cell):
    async with Gateway(sim_cell.endpoint) as g:
        async with g.http.get("/") as r:
            assert r.status == 200 and r.content_type == "text/html"
            html = await r.text()
            assert "default-src 'self'" in r.headers["Content-Security-Policy"]
        # every script and stylesheet the page names is served from the gateway itself (no CDN)
        import re

        refs = re.findall(r'(?:src|href)="([^"]+\.(?:js|css))"', html)
        assert refs and all(ref.startswith("/static/") for ref in refs)
        for ref in refs:
            async with g.http.get(ref) as r:
                assert r.status == 200, ref
                assert len(await r.read()) > 100
