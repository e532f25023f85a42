#![allow(clippy::unwrap_used)]
//! `gtpfa vlm` against a chat-completions server on loopback.
//!
//! Exit codes: 0 parsed and grounded reply; 2 bad input (no endpoint/model, reply that does not
//! parse or ground, any warning with --strict); 1 the call failed (unreachable, HTTP error, not a
//! chat completion). The request carries the answer's JSON schema unless --no-schema; a server
//! that rejects it is asked once more for text.

use std::io::{BufRead, BufReader, Read, Write};
use std::net::{TcpListener, TcpStream};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use assert_cmd::Command;
use base64::Engine as _;
use serde_json::{Value, json};

/// A request as the server saw it.
#[derive(Debug)]
struct Seen {
    method: String,
    path: String,
    headers: Vec<(String, String)>,
    body: String,
}

impl Seen {
    fn header(&self, name: &str) -> Option<&str> {
        self.headers.iter().find(|(k, _)| k.eq_ignore_ascii_case(name)).map(|(_, v)| v.as_str())
    }
}

/// Serves one canned response per connection, in order, then stops; gives up after 60 s.
fn serve(responses: Vec<(u16, String)>) -> (String, JoinHandle<Vec<Seen>>) {
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    listener.set_nonblocking(true).unwrap();
    let base = format!("http://{}/v1", listener.local_addr().unwrap());
    let handle = std::thread::spawn(move || {
        let deadline = Instant::now() + Duration::from_secs(60);
        let mut seen = Vec::new();
        for (status, body) in responses {
            let stream = loop {
                match listener.accept() {
                    Ok((s, _)) => break Some(s),
                    Err(_) if Instant::now() < deadline => std::thread::sleep(Duration::from_millis(5)),
                    Err(_) => break None,
                }
            };
            let Some(stream) = stream else { break };
            seen.push(answer(stream, status, &body));
        }
        seen
    });
    (base, handle)
}

fn answer(mut stream: TcpStream, status: u16, body: &str) -> Seen {
    stream.set_nonblocking(false).unwrap();
    stream.set_read_timeout(Some(Duration::from_secs(20))).unwrap();
    let mut reader = BufReader::new(stream.try_clone().unwrap());
    let mut line = String::new();
    reader.read_line(&mut line).unwrap();
    let mut parts = line.split_whitespace();
    let (method, path) = (parts.next().unwrap_or("").to_owned(), parts.next().unwrap_or("").to_owned());
    let mut headers = Vec::new();
    loop {
        let mut h = String::new();
        reader.read_line(&mut h).unwrap();
        let h = h.trim_end();
        if h.is_empty() {
            break;
        }
        if let Some((k, v)) = h.split_once(':') {
            headers.push((k.trim().to_owned(), v.trim().to_owned()));
        }
    }
    let len: usize =
        headers.iter().find(|(k, _)| k.eq_ignore_ascii_case("content-length")).map_or(0, |(_, v)| v.parse().unwrap());
    let mut buf = vec![0; len];
    reader.read_exact(&mut buf).unwrap();
    let reason = match status {
        200 => "OK",
        400 => "Bad Request",
        401 => "Unauthorized",
        422 => "Unprocessable Entity",
        429 => "Too Many Requests",
        _ => "Internal Server Error",
    };
    let resp = format!(
        "HTTP/1.1 {status} {reason}\r\nContent-Type: application/json\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{body}",
        body.len()
    );
    stream.write_all(resp.as_bytes()).unwrap();
    stream.flush().unwrap();
    Seen { method, path, headers, body: String::from_utf8(buf).unwrap() }
}

const REPLY: &str = "```text
preferred_grasp_region: middle-to-rear of `handle`; marks 2, 4
forbidden_grasp_region: `hook`, `hook_root` and the tip of `handle` next to the hook
optional_buffer_region: 2 cm of `handle` before `hook_root`
geometric_rule: approach from above; no approach from below
explanation: the hook must stay free to catch the cube and pull it back
```";

fn completion(content: &str) -> String {
    json!({
        "id": "chatcmpl-test",
        "object": "chat.completion",
        "model": "loopback-vlm",
        "choices": [{ "index": 0, "message": { "role": "assistant", "content": content }, "finish_reason": "stop" }]
    })
    .to_string()
}

/// `gtpfa vlm` with a clean environment, a small candidate set and fast retries.
fn gtpfa_vlm(dir: &std::path::Path) -> Command {
    let mut cmd = Command::cargo_bin("gtpfa").unwrap();
    for k in ["GTPFA_VLM_BASE_URL", "OPENAI_BASE_URL", "GTPFA_VLM_MODEL", "GTPFA_VLM_API_KEY", "OPENAI_API_KEY"] {
        cmd.env_remove(k);
    }
    cmd.current_dir(dir).args(["vlm", "--task", "pull-cube-tool", "-n", "300", "--backoff-ms", "10"]);
    cmd
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

#[test]
fn sends_prompt_and_png_and_parses_the_reply() {
    let dir = tempfile::tempdir().unwrap();
    let (base, server) = serve(vec![(200, completion(REPLY))]);
    let out = gtpfa_vlm(dir.path())
        .args(["--endpoint", &base, "--model", "test-model", "--api-key", "sk-loopback", "--out", "reply.txt"])
        .args(["--save-prompt", "sent.md"])
        .output()
        .unwrap();
    let stdout = text(&out.stdout);
    assert!(out.status.success(), "stdout:\n{stdout}\nstderr:\n{}", text(&out.stderr));
    assert!(stdout.contains("preferred_grasp_region: middle-to-rear of `handle`; marks 2, 4"), "{stdout}");
    assert!(stdout.contains("geometric_rule: approach from above; no approach from below"), "{stdout}");
    assert!(stdout.contains("model loopback-vlm, 1 attempt(s)"), "{stdout}");
    assert_eq!(std::fs::read_to_string(dir.path().join("reply.txt")).unwrap(), REPLY, "the raw reply is saved as is");
    let marks =
        gtpfa::prior::MarkFile::from_json_str(&std::fs::read_to_string(dir.path().join("reply.marks.json")).unwrap())
            .unwrap();
    assert!(!marks.marks.is_empty());

    let seen = server.join().unwrap();
    assert_eq!(seen.len(), 1);
    let req = &seen[0];
    assert_eq!((req.method.as_str(), req.path.as_str()), ("POST", "/v1/chat/completions"));
    assert_eq!(req.header("authorization"), Some("Bearer sk-loopback"));
    assert!(req.header("content-type").unwrap().starts_with("application/json"));
    let body: Value = serde_json::from_str(&req.body).unwrap();
    assert_eq!(body["model"], "test-model");
    assert_eq!(body["temperature"], 0.0);
    assert_eq!(body["messages"][0]["role"], "system");
    let user = &body["messages"][1];
    assert_eq!(user["role"], "user");
    assert_eq!(user["content"][0]["type"], "text");
    let prompt = user["content"][0]["text"].as_str().unwrap();
    assert!(prompt.contains("`hook_root`") && prompt.contains("`preferred_grasp_region`"), "{prompt}");
    assert_eq!(prompt, std::fs::read_to_string(dir.path().join("sent.md")).unwrap());
    assert_eq!(user["content"][1]["type"], "image_url");
    let url = user["content"][1]["image_url"]["url"].as_str().unwrap();
    let b64 = url.strip_prefix("data:image/png;base64,").expect("a PNG data URL");
    let png = base64::engine::general_purpose::STANDARD.decode(b64).expect("valid base64");
    assert!(png.starts_with(b"\x89PNG\r\n\x1a\n"), "the image is not a PNG");
    assert_eq!(&png[12..16], b"IHDR");
    let w = u32::from_be_bytes(png[16..20].try_into().unwrap());
    let h = u32::from_be_bytes(png[20..24].try_into().unwrap());
    assert_eq!((w, h), (768, 576));
}

#[test]
fn configuration_from_the_environment() {
    let dir = tempfile::tempdir().unwrap();
    let (base, server) = serve(vec![(200, completion(REPLY))]);
    let out = gtpfa_vlm(dir.path())
        .env("OPENAI_BASE_URL", &base)
        .env("GTPFA_VLM_MODEL", "env-model")
        .env("OPENAI_API_KEY", "sk-from-env")
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(dir.path().join("reply.txt").exists(), "default --out is reply.txt");
    let seen = server.join().unwrap();
    assert_eq!(seen[0].header("authorization"), Some("Bearer sk-from-env"));
    let body: Value = serde_json::from_str(&seen[0].body).unwrap();
    assert_eq!(body["model"], "env-model");
}

#[test]
fn retries_after_a_server_error() {
    let dir = tempfile::tempdir().unwrap();
    let (base, server) = serve(vec![
        (500, r#"{"error": {"message": "overloaded"}}"#.into()),
        (429, r#"{"error": {"message": "slow down"}}"#.into()),
        (200, completion(REPLY)),
    ]);
    let out = gtpfa_vlm(dir.path()).args(["--endpoint", &base, "--model", "m", "--retries", "3"]).output().unwrap();
    let stdout = text(&out.stdout);
    assert!(out.status.success(), "{stdout}\n{}", text(&out.stderr));
    assert!(stdout.contains("3 attempt(s)"), "{stdout}");
    assert_eq!(server.join().unwrap().len(), 3);
}

#[test]
fn gives_up_after_the_retries_with_the_status_and_body() {
    let dir = tempfile::tempdir().unwrap();
    let err = || (503, r#"{"error": {"message": "maintenance window"}}"#.to_owned());
    let (base, server) = serve(vec![err(), err()]);
    let out = gtpfa_vlm(dir.path()).args(["--endpoint", &base, "--model", "m", "--retries", "1"]).output().unwrap();
    let stderr = text(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("HTTP 503") && stderr.contains("maintenance window") && stderr.contains("2 attempt(s)"),
        "{stderr}"
    );
    assert_eq!(server.join().unwrap().len(), 2);
}

#[test]
fn unauthorised_is_not_retried() {
    let dir = tempfile::tempdir().unwrap();
    let (base, server) = serve(vec![(401, r#"{"error": {"message": "bad key"}}"#.into())]);
    let out = gtpfa_vlm(dir.path()).args(["--endpoint", &base, "--model", "m", "--retries", "3"]).output().unwrap();
    let stderr = text(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("HTTP 401") && stderr.contains("bad key"), "{stderr}");
    assert_eq!(server.join().unwrap().len(), 1);
}

/// A reply that is not a task prior: exit 2, a message with `wanted` and the file name, and the
/// reply saved in `file` exactly as it came.
fn reply_exits_2_and_is_kept(reply: &str, file: &str, wanted: &str) {
    let dir = tempfile::tempdir().unwrap();
    let (base, server) = serve(vec![(200, completion(reply))]);
    let out = gtpfa_vlm(dir.path()).args(["--endpoint", &base, "--model", "m", "--out", file]).output().unwrap();
    let stderr = text(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains(wanted) && stderr.contains(file), "{stderr}");
    assert_eq!(std::fs::read_to_string(dir.path().join(file)).unwrap(), reply, "the reply is saved as is");
    server.join().unwrap();
}

#[test]
fn a_reply_that_does_not_parse_exits_2_and_is_kept() {
    reply_exits_2_and_is_kept("I would grasp the handle, away from the hook.", "r.txt", "preferred_grasp_region");
}

#[test]
fn an_empty_reply_exits_2_and_is_kept() {
    reply_exits_2_and_is_kept("", "empty.txt", "empty reply");
}

#[test]
fn a_garbage_reply_exits_2_and_is_kept() {
    reply_exits_2_and_is_kept("\u{fffd}\u{0}@@ preferred: ???\n{not json\n\t```", "junk.txt", "not a task prior");
}

#[test]
fn an_answer_that_is_not_a_chat_completion_exits_1() {
    let dir = tempfile::tempdir().unwrap();
    let (base, server) = serve(vec![(200, "<html>proxy login</html>".into()), (200, r#"{"choices": []}"#.into())]);
    let out = gtpfa_vlm(dir.path()).args(["--endpoint", &base, "--model", "m"]).output().unwrap();
    let stderr = text(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("not a chat completion") && stderr.contains("proxy login"), "{stderr}");
    let out = gtpfa_vlm(dir.path()).args(["--endpoint", &base, "--model", "m"]).output().unwrap();
    let stderr = text(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("choices[0].message"), "{stderr}");
    server.join().unwrap();
}

#[test]
fn a_completion_without_content_is_an_error_and_the_answer_is_kept() {
    let dir = tempfile::tempdir().unwrap();
    let body = r#"{"choices": [{"message": {"role": "assistant", "content": null}}], "model": "m"}"#;
    let (base, server) = serve(vec![(200, body.into())]);
    let out = gtpfa_vlm(dir.path()).args(["--endpoint", &base, "--model", "m"]).output().unwrap();
    let stderr = text(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("`choices[0].message.content` is missing or not text"), "{stderr}");
    assert!(stderr.contains("answer is saved to") && stderr.contains(".answer.txt"), "{stderr}");
    let saved = std::fs::read_dir(dir.path())
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .find(|p| p.to_string_lossy().ends_with(".answer.txt"))
        .expect("the raw answer is saved");
    assert_eq!(std::fs::read_to_string(saved).unwrap(), body);
    server.join().unwrap();
}

#[test]
fn no_server_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    // A port that was free a moment ago: nothing listens there.
    let port = TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let url = format!("http://127.0.0.1:{port}/v1");
    let out = gtpfa_vlm(dir.path()).args(["--endpoint", &url, "--model", "m", "--retries", "1"]).output().unwrap();
    let stderr = text(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("cannot reach the VLM") && stderr.contains(&url) && stderr.contains("2 attempt(s)"),
        "{stderr}"
    );
    assert!(!dir.path().join("reply.txt").exists(), "no reply file without a reply");
}

#[test]
fn missing_configuration_exits_2_and_says_what_to_set() {
    let dir = tempfile::tempdir().unwrap();
    let out = gtpfa_vlm(dir.path()).output().unwrap();
    let stderr = text(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("--endpoint") && stderr.contains("GTPFA_VLM_BASE_URL"), "{stderr}");
    let out = gtpfa_vlm(dir.path()).args(["--endpoint", "http://127.0.0.1:9/v1"]).output().unwrap();
    let stderr = text(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("--model") && stderr.contains("GTPFA_VLM_MODEL"), "{stderr}");
    let out = gtpfa_vlm(dir.path()).args(["--endpoint", "ftp://x", "--model", "m"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(text(&out.stderr).contains("http://"));
}

#[test]
fn help_explains_configuration_and_exit_codes() {
    let out = Command::cargo_bin("gtpfa").unwrap().args(["vlm", "--help"]).output().unwrap();
    let help = text(&out.stdout);
    for needle in ["GTPFA_VLM_BASE_URL", "OPENAI_API_KEY", "GTPFA_VLM_MODEL", "Exit codes", "chat/completions"] {
        assert!(help.contains(needle), "`gtpfa vlm --help` lacks {needle}:\n{help}");
    }
}

/// A structured JSON answer for l_tool, as a strict schema has it (every member, `null` where
/// unused); `forbidden` is the list of forbidden part names.
fn json_answer(forbidden: &[&str], forbidden_text: &str) -> String {
    let entry = |part: &str| {
        json!({"part": part, "mark": null, "from_end": null, "start": null, "end": null, "unit": null,
               "near": null, "within": null, "side": null})
    };
    json!({
        "preferred_grasp_region": "rear half of `handle`",
        "forbidden_grasp_region": forbidden_text,
        "optional_buffer_region": "none",
        "geometric_rule": "no approach from below",
        "explanation": "the hook must stay free to catch the cube",
        "regions": {
            "preferred": [{"part": "handle", "mark": null, "from_end": "rear", "start": 0.0, "end": 0.5,
                           "unit": "fraction", "near": null, "within": null, "side": null}],
            "forbidden": forbidden.iter().map(|p| entry(p)).collect::<Vec<_>>(),
            "buffer": []
        },
        "rules": [{"code": "no_approach_from_below", "value": null, "part": null}]
    })
    .to_string()
}

fn request_json(seen: &Seen) -> Value {
    serde_json::from_str(&seen.body).unwrap()
}

fn prompt_of(body: &Value) -> &str {
    body["messages"][1]["content"][0]["text"].as_str().unwrap()
}

/// The explanation line of a field (`forbidden: …`) on stdout.
fn explain_line<'a>(stdout: &'a str, field: &str) -> &'a str {
    stdout
        .lines()
        .map(str::trim)
        .find(|l| l.starts_with(&format!("{field}:")))
        .unwrap_or_else(|| panic!("no `{field}:` grounding line:\n{stdout}"))
}

#[test]
fn sends_the_answer_schema_and_grounds_the_structured_answer() {
    let dir = tempfile::tempdir().unwrap();
    let answer = json_answer(&["hook", "hook_root"], "`hook` and `hook_root`");
    let (base, server) = serve(vec![(200, completion(&answer))]);
    let out = gtpfa_vlm(dir.path())
        .args(["--endpoint", &base, "--model", "m", "--strict", "--save-prompt", "sent.md"])
        .output()
        .unwrap();
    let (stdout, stderr) = (text(&out.stdout), text(&out.stderr));
    assert!(out.status.success(), "stdout:\n{stdout}\nstderr:\n{stderr}");
    assert!(stdout.contains("grounding on `l_tool`") && stdout.contains("forbidden from structured"), "{stdout}");
    let forbidden = explain_line(&stdout, "forbidden");
    assert!(forbidden.contains("part `hook`") && forbidden.contains("part `hook_root`"), "{forbidden}");
    let preferred = explain_line(&stdout, "preferred");
    assert!(preferred.contains("handle"), "{preferred}");
    assert!(explain_line(&stdout, "rules").contains("structured"), "{stdout}");
    assert!(!stderr.contains("warning:") && !stderr.contains("note:"), "{stderr}");
    assert_eq!(std::fs::read_to_string(dir.path().join("reply.txt")).unwrap(), answer);

    let seen = server.join().unwrap();
    assert_eq!(seen.len(), 1);
    let body = request_json(&seen[0]);
    let rf = &body["response_format"];
    assert_eq!(rf["type"], "json_schema", "{rf}");
    assert_eq!(rf["json_schema"]["strict"], true);
    assert_eq!(rf["json_schema"]["name"], "task_prior");
    let schema = &rf["json_schema"]["schema"];
    let parts = schema["properties"]["regions"]["properties"]["forbidden"]["items"]["properties"]["part"]["enum"]
        .as_array()
        .unwrap();
    for part in ["handle", "hook_root", "hook"] {
        assert!(parts.iter().any(|p| p == part), "part {part} is not in the schema's enum {parts:?}");
    }
    let marks =
        gtpfa::prior::MarkFile::from_json_str(&std::fs::read_to_string(dir.path().join("reply.marks.json")).unwrap())
            .unwrap();
    let ids = schema["properties"]["regions"]["properties"]["preferred"]["items"]["properties"]["mark"]["enum"]
        .as_array()
        .unwrap();
    for m in &marks.marks {
        assert!(ids.iter().any(|i| i == m.id), "mark {} is not in the schema", m.id);
    }
    let prompt = prompt_of(&body);
    assert!(prompt.contains("Answer with one JSON object and nothing else"), "{prompt}");
    assert!(prompt.contains("15 cm along x"), "the prompt lists the parts' geometry");
    assert_eq!(prompt, std::fs::read_to_string(dir.path().join("sent.md")).unwrap());
}

#[test]
fn a_server_without_json_schema_is_asked_again_for_text() {
    let cases = [
        (400, r#"{"error": {"message": "response_format of type json_schema is not supported by this model"}}"#),
        (422, "Unsupported parameter: response_format"),
    ];
    for (status, error) in cases {
        let dir = tempfile::tempdir().unwrap();
        let (base, server) = serve(vec![(status, error.to_owned()), (200, completion(REPLY))]);
        let out = gtpfa_vlm(dir.path())
            .args(["--endpoint", &base, "--model", "m", "--retries", "3", "--save-prompt", "sent.md"])
            .output()
            .unwrap();
        let (stdout, stderr) = (text(&out.stdout), text(&out.stderr));
        assert!(out.status.success(), "HTTP {status}: stdout:\n{stdout}\nstderr:\n{stderr}");
        let msg = if status == 400 {
            "response_format of type json_schema is not supported by this model"
        } else {
            "Unsupported parameter: response_format"
        };
        let note = format!(
            "note: {base}/chat/completions does not accept response_format json_schema (HTTP {status}: {msg}); asked again for text"
        );
        assert!(stderr.contains(&note), "wanted {note}\nin\n{stderr}");
        assert!(stdout.contains("2 attempt(s)"), "{stdout}");
        assert!(explain_line(&stdout, "forbidden").contains("hook"), "{stdout}");
        let seen = server.join().unwrap();
        assert_eq!(seen.len(), 2, "one request with the schema, one without");
        let (first, second) = (request_json(&seen[0]), request_json(&seen[1]));
        assert_eq!(first["response_format"]["type"], "json_schema");
        assert!(second.get("response_format").is_none(), "{}", second["response_format"]);
        assert!(prompt_of(&first).contains("one JSON object and nothing else"));
        let text_prompt = prompt_of(&second);
        assert!(text_prompt.contains("followed by a fenced ```json block"), "{text_prompt}");
        assert_eq!(text_prompt, std::fs::read_to_string(dir.path().join("sent.md")).unwrap(), "the prompt sent last");
    }
}

#[test]
fn a_400_about_something_else_is_not_retried_without_the_schema() {
    let dir = tempfile::tempdir().unwrap();
    // One canned answer: a second request (a wrong fallback) would find nobody listening.
    let (base, server) = serve(vec![(400, r#"{"error": {"message": "invalid api key format"}}"#.into())]);
    let out = gtpfa_vlm(dir.path()).args(["--endpoint", &base, "--model", "m", "--retries", "3"]).output().unwrap();
    let stderr = text(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("HTTP 400") && stderr.contains("invalid api key format"), "{stderr}");
    assert!(stderr.contains("1 attempt(s)") && !stderr.contains("note:"), "{stderr}");
    assert!(!dir.path().join("reply.txt").exists());
    assert_eq!(server.join().unwrap().len(), 1);
}

#[test]
fn no_schema_asks_for_text_and_a_json_block() {
    let dir = tempfile::tempdir().unwrap();
    let reply = "preferred_grasp_region: rear half of `handle`
forbidden_grasp_region: `hook`
optional_buffer_region: none
geometric_rule: no approach from below
explanation: the hook must stay free
```json
{\"regions\": {\"preferred\": [{\"part\": \"handle\", \"from_end\": \"rear\", \"start\": 0, \"end\": 0.5}],
               \"forbidden\": [{\"part\": \"hook\"}, {\"part\": \"hook_root\"}], \"buffer\": []},
 \"rules\": [{\"code\": \"no_approach_from_below\"}]}
```";
    let (base, server) = serve(vec![(200, completion(reply))]);
    let out = gtpfa_vlm(dir.path()).args(["--endpoint", &base, "--model", "m", "--no-schema"]).output().unwrap();
    let (stdout, stderr) = (text(&out.stdout), text(&out.stderr));
    assert!(out.status.success(), "stdout:\n{stdout}\nstderr:\n{stderr}");
    assert!(explain_line(&stdout, "forbidden").contains("part `hook_root`"), "{stdout}");
    let seen = server.join().unwrap();
    let body = request_json(&seen[0]);
    assert!(body.get("response_format").is_none());
    assert!(prompt_of(&body).contains("followed by a fenced ```json block"));
}

#[test]
fn a_structured_entry_naming_no_part_is_a_warning_and_strict_makes_it_an_error() {
    let answer = json_answer(&["blade"], "`hook`");
    for strict in [false, true] {
        let dir = tempfile::tempdir().unwrap();
        let (base, server) = serve(vec![(200, completion(&answer))]);
        let mut cmd = gtpfa_vlm(dir.path());
        cmd.args(["--endpoint", &base, "--model", "m"]);
        if strict {
            cmd.arg("--strict");
        }
        let out = cmd.output().unwrap();
        let (stdout, stderr) = (text(&out.stdout), text(&out.stderr));
        assert!(
            stderr.contains("warning:") && stderr.contains("regions.forbidden[0]") && stderr.contains("`blade`"),
            "{stderr}"
        );
        // The forbidden field falls back to its text.
        assert!(explain_line(&stdout, "forbidden").contains("hook"), "{stdout}");
        if strict {
            assert_eq!(out.status.code(), Some(2), "{stderr}");
            assert!(stderr.contains("--strict") && stderr.contains("reply.txt"), "{stderr}");
        } else {
            assert!(out.status.success(), "{stderr}");
        }
        assert_eq!(std::fs::read_to_string(dir.path().join("reply.txt")).unwrap(), answer);
        server.join().unwrap();
    }
}

#[test]
fn a_reply_where_nothing_grounds_exits_2_and_is_kept() {
    reply_exits_2_and_is_kept(
        "preferred_grasp_region: the frobnicator\nforbidden_grasp_region: the wibblewobble\n",
        "nothing.txt",
        "does not ground on `l_tool`",
    );
}
