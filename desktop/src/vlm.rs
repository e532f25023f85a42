//! An OpenAI-compatible chat-completions client that asks a VLM for a task prior.
//!
//! One request: `POST {base_url}/chat/completions` with a JSON body
//!
//! ```json
//! { "model": "...", "temperature": 0.0,
//!   "messages": [
//!     { "role": "system", "content": "<gtpfa::prior::SYSTEM_PROMPT>" },
//!     { "role": "user", "content": [
//!         { "type": "text", "text": "<the prompt>" },
//!         { "type": "image_url", "image_url": { "url": "data:image/png;base64,<the SoM image>" } } ] } ],
//!   "response_format": { "type": "json_schema",
//!     "json_schema": { "name": "task_prior", "strict": true, "schema": <gtpfa::prior::answer_schema> } } }
//! ```
//!
//! (`response_format` only when a schema is given: `gtpfa vlm` sends one unless `--no-schema`;
//! a server that rejects it is recognised by [`schema_rejected`] and asked again without it)
//! and `Authorization: Bearer <key>` when a key is known. The answer is
//! `choices[0].message.content` (a string, or a list of `{type: "text", text}` parts).
//!
//! Configuration comes from flags first, then the environment: `GTPFA_VLM_BASE_URL` (fallback
//! `OPENAI_BASE_URL`), `GTPFA_VLM_MODEL`, `GTPFA_VLM_API_KEY` (fallback `OPENAI_API_KEY`). A base
//! URL that already ends in `/chat/completions` is used as it is.
//!
//! Failures retried with exponential backoff (honouring a `Retry-After` of whole seconds, capped
//! at 30 s): HTTP 429 and 5xx, refused or dropped connections and timeouts. Not retried: other
//! HTTP statuses (401, 404, …) and answers that are not chat completions. A 400/422/501 that
//! rejects the `response_format` is not retried either; [`schema_rejected`] tells it apart so
//! the caller can ask once more without a schema.

use std::time::Duration;

use base64::Engine as _;
use serde_json::{Value, json};

/// Environment variables read, in order of preference, for each setting.
pub const ENV_BASE_URL: [&str; 2] = ["GTPFA_VLM_BASE_URL", "OPENAI_BASE_URL"];
/// See [`ENV_BASE_URL`].
pub const ENV_MODEL: [&str; 1] = ["GTPFA_VLM_MODEL"];
/// See [`ENV_BASE_URL`].
pub const ENV_API_KEY: [&str; 2] = ["GTPFA_VLM_API_KEY", "OPENAI_API_KEY"];

/// Where to send the request.
#[derive(Clone, PartialEq, Eq)]
pub struct Endpoint {
    /// The full `…/chat/completions` URL.
    pub url: String,
    /// Model name.
    pub model: String,
    /// Bearer token, if any.
    pub api_key: Option<String>,
}

impl std::fmt::Debug for Endpoint {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Endpoint")
            .field("url", &self.url)
            .field("model", &self.model)
            .field("api_key", &self.api_key.as_ref().map(|_| "<set>"))
            .finish()
    }
}

/// How to send it.
#[derive(Clone, Debug, PartialEq)]
pub struct ClientConfig {
    /// Whole-request timeout.
    pub timeout: Duration,
    /// Connection timeout.
    pub connect_timeout: Duration,
    /// Extra attempts after the first.
    pub retries: u32,
    /// Wait before the first retry; doubles each time, capped at 30 s.
    pub backoff: Duration,
    /// Sampling temperature.
    pub temperature: f32,
    /// `max_tokens`, when set.
    pub max_tokens: Option<u32>,
}

impl Default for ClientConfig {
    fn default() -> Self {
        Self {
            timeout: Duration::from_secs(120),
            connect_timeout: Duration::from_secs(10),
            retries: 3,
            backoff: Duration::from_millis(500),
            temperature: 0.0,
            max_tokens: None,
        }
    }
}

/// What can go wrong talking to the VLM.
#[derive(Debug, thiserror::Error)]
pub enum VlmError {
    /// No base URL from flag or environment.
    #[error(
        "no VLM endpoint: pass --endpoint URL (e.g. http://localhost:8000/v1) or set GTPFA_VLM_BASE_URL (or OPENAI_BASE_URL)"
    )]
    MissingEndpoint,
    /// No model from flag or environment.
    #[error("no VLM model: pass --model NAME or set GTPFA_VLM_MODEL")]
    MissingModel,
    /// The base URL is not http(s).
    #[error("bad VLM endpoint `{0}`: it must start with http:// or https://")]
    BadEndpoint(String),
    /// The server could not be reached.
    #[error("cannot reach the VLM at {url} after {attempts} attempt(s): {detail}")]
    Unreachable {
        /// The URL.
        url: String,
        /// Attempts made.
        attempts: u32,
        /// The transport error.
        detail: String,
    },
    /// The server answered with an error status.
    #[error("the VLM at {url} answered HTTP {status} (after {attempts} attempt(s)): {excerpt}")]
    Http {
        /// The URL.
        url: String,
        /// HTTP status.
        status: u16,
        /// Attempts made.
        attempts: u32,
        /// The start of the response body.
        excerpt: String,
        /// The server's error message: `error.message` of an OpenAI-style JSON body, else the
        /// excerpt.
        message: String,
    },
    /// The server answered 200 but not with a chat completion.
    #[error("the answer from {url} is not a chat completion: {detail}")]
    BadResponse {
        /// The URL.
        url: String,
        /// What is missing or malformed.
        detail: String,
        /// The answer's body as received (the caller saves it).
        body: String,
    },
}

/// Resolves the endpoint from flags, then `env` (a lookup such as `std::env::var(..).ok()`).
pub fn endpoint(
    base_url: Option<&str>,
    model: Option<&str>,
    api_key: Option<&str>,
    env: impl Fn(&str) -> Option<String>,
) -> Result<Endpoint, VlmError> {
    let from_env = |names: &[&str]| names.iter().find_map(|n| env(n).filter(|v| !v.trim().is_empty()));
    let base = base_url.map(str::to_owned).or_else(|| from_env(&ENV_BASE_URL)).ok_or(VlmError::MissingEndpoint)?;
    let base = base.trim().trim_end_matches('/').to_owned();
    if !(base.starts_with("http://") || base.starts_with("https://")) {
        return Err(VlmError::BadEndpoint(base));
    }
    let url = if base.ends_with("/chat/completions") { base } else { format!("{base}/chat/completions") };
    let model = model.map(str::to_owned).or_else(|| from_env(&ENV_MODEL)).ok_or(VlmError::MissingModel)?;
    let api_key = api_key.map(str::to_owned).or_else(|| from_env(&ENV_API_KEY));
    Ok(Endpoint { url, model, api_key })
}

/// The `name` of the JSON schema sent as `response_format`.
pub const SCHEMA_NAME: &str = "task_prior";

/// The request body (see the module docs); `schema` becomes a strict `json_schema` response format.
pub fn request_body(
    endpoint: &Endpoint,
    config: &ClientConfig,
    prompt: &str,
    png: &[u8],
    schema: Option<&Value>,
) -> Value {
    let image = format!("data:image/png;base64,{}", base64::engine::general_purpose::STANDARD.encode(png));
    let mut body = json!({
        "model": endpoint.model,
        "temperature": config.temperature,
        "messages": [
            { "role": "system", "content": gtpfa::prior::SYSTEM_PROMPT },
            { "role": "user", "content": [
                { "type": "text", "text": prompt },
                { "type": "image_url", "image_url": { "url": image } }
            ] }
        ]
    });
    if let Some(o) = body.as_object_mut() {
        if let Some(n) = config.max_tokens {
            o.insert("max_tokens".into(), json!(n));
        }
        if let Some(schema) = schema {
            o.insert(
                "response_format".into(),
                json!({ "type": "json_schema", "json_schema": { "name": SCHEMA_NAME, "strict": true, "schema": schema } }),
            );
        }
    }
    body
}

/// Whether an error answer says that the server does not take `response_format` /
/// `json_schema`: HTTP 400, 422 or 501 whose message mentions `response_format`, `json_schema`,
/// `schema`, `not supported` or `unsupported` (case-insensitive). "response_format of type
/// json_schema is not supported by this model" is; "invalid api key format" is not.
pub fn schema_rejected(status: u16, message: &str) -> bool {
    let m = message.to_ascii_lowercase();
    matches!(status, 400 | 422 | 501)
        && ["response_format", "response format", "json_schema", "schema", "not supported", "unsupported"]
            .iter()
            .any(|k| m.contains(k))
}

/// A chat completion's text and how it was obtained.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Completion {
    /// `choices[0].message.content`.
    pub content: String,
    /// The model the server says answered.
    pub model: Option<String>,
    /// Attempts it took.
    pub attempts: u32,
}

/// Sends the prompt and the image and returns the reply text.
/// With `schema`, the answer is asked for as JSON in that schema (`response_format`).
pub fn complete(
    endpoint: &Endpoint,
    config: &ClientConfig,
    prompt: &str,
    png: &[u8],
    schema: Option<&Value>,
) -> Result<Completion, VlmError> {
    // rustls needs a process-wide crypto provider for https; a second install is a no-op error.
    // ring (classical key exchange only, hence the deprecation) keeps the build free of the
    // cmake/C toolchain that aws-lc-rs needs.
    #[allow(deprecated)]
    let _ = rustls::crypto::ring::default_provider().install_default();
    let agent: ureq::Agent = ureq::Agent::config_builder()
        .timeout_global(Some(config.timeout))
        .timeout_connect(Some(config.connect_timeout))
        .http_status_as_error(false)
        .build()
        .new_agent();
    let body = request_body(endpoint, config, prompt, png, schema).to_string();
    let url = endpoint.url.clone();
    let mut attempt = 0;
    loop {
        attempt += 1;
        let mut req = agent.post(&url).header("Content-Type", "application/json");
        if let Some(k) = &endpoint.api_key {
            req = req.header("Authorization", format!("Bearer {k}"));
        }
        let last = attempt > config.retries;
        let wait = config.backoff.saturating_mul(1 << (attempt - 1).min(16)).min(Duration::from_secs(30));
        match req.send(body.as_bytes()) {
            Ok(mut resp) => {
                let status = resp.status().as_u16();
                let retry_after = resp
                    .headers()
                    .get("retry-after")
                    .and_then(|v| v.to_str().ok())
                    .and_then(|v| v.trim().parse::<u64>().ok())
                    .map(|s| Duration::from_secs(s.min(30)));
                let text = resp.body_mut().with_config().limit(32 << 20).read_to_string().unwrap_or_default();
                if status == 200 || (200..300).contains(&status) {
                    return parse_completion(&url, &text, attempt);
                }
                if !last && (status == 429 || (500..600).contains(&status)) {
                    std::thread::sleep(retry_after.unwrap_or(wait));
                    continue;
                }
                return Err(VlmError::Http {
                    url,
                    status,
                    attempts: attempt,
                    excerpt: excerpt(&text),
                    message: error_message(&text),
                });
            }
            Err(e) => {
                let retryable = matches!(
                    e,
                    ureq::Error::Io(_)
                        | ureq::Error::ConnectionFailed
                        | ureq::Error::Timeout(_)
                        | ureq::Error::BodyStalled
                );
                if retryable && !last {
                    std::thread::sleep(wait);
                    continue;
                }
                return Err(VlmError::Unreachable { url, attempts: attempt, detail: e.to_string() });
            }
        }
    }
}

fn parse_completion(url: &str, text: &str, attempts: u32) -> Result<Completion, VlmError> {
    let bad = |detail: String| VlmError::BadResponse { url: url.into(), detail, body: text.to_owned() };
    let v: Value = serde_json::from_str(text).map_err(|e| bad(format!("not JSON ({e}): {}", excerpt(text))))?;
    if let Some(err) = v.get("error") {
        let msg = err.get("message").and_then(Value::as_str).map_or_else(|| err.to_string(), str::to_owned);
        return Err(bad(format!("the server reports an error: {msg}")));
    }
    let message = v
        .get("choices")
        .and_then(|c| c.get(0))
        .and_then(|c| c.get("message"))
        .ok_or_else(|| bad(format!("no `choices[0].message`: {}", excerpt(text))))?;
    let content = match message.get("content") {
        Some(Value::String(s)) => s.clone(),
        Some(Value::Array(parts)) => {
            parts.iter().filter_map(|p| p.get("text").and_then(Value::as_str)).collect::<Vec<_>>().join("\n")
        }
        _ => {
            let refusal = message.get("refusal").and_then(Value::as_str);
            return Err(bad(match refusal {
                Some(r) => format!("the model refused: {r}"),
                None => "`choices[0].message.content` is missing or not text".into(),
            }));
        }
    };
    // An empty content is still a reply: the caller saves it and reports that it does not parse.
    Ok(Completion { content, model: v.get("model").and_then(Value::as_str).map(str::to_owned), attempts })
}

/// `error.message` (or `error` as text, or `message`) of a JSON error body, else its excerpt.
fn error_message(text: &str) -> String {
    let from_json = serde_json::from_str::<Value>(text).ok().and_then(|v| {
        let err = v.get("error").unwrap_or(&v);
        match err.get("message").or_else(|| err.get("detail")) {
            Some(Value::String(m)) => Some(m.clone()),
            Some(other) => Some(other.to_string()),
            None => err.as_str().map(str::to_owned),
        }
    });
    from_json.map_or_else(|| excerpt(text), |m| excerpt(&m))
}

/// The first 300 characters of a body, on one line.
fn excerpt(text: &str) -> String {
    let one_line: String = text.split_whitespace().collect::<Vec<_>>().join(" ");
    if one_line.is_empty() {
        return "(empty body)".into();
    }
    let mut out: String = one_line.chars().take(300).collect();
    if one_line.chars().count() > 300 {
        out.push('…');
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn schema_rejection_is_recognised_only_for_format_errors() {
        assert!(schema_rejected(400, "response_format of type json_schema is not supported by this model"));
        assert!(schema_rejected(422, "Unsupported value: 'response_format.type'"));
        assert!(schema_rejected(501, "Not Supported"));
        assert!(!schema_rejected(400, "invalid api key format"));
        assert!(!schema_rejected(401, "json_schema is not supported"));
        assert!(!schema_rejected(500, "json_schema is not supported"));
    }

    #[test]
    fn error_messages_from_json_or_text() {
        assert_eq!(error_message(r#"{"error": {"message": "no json_schema here"}}"#), "no json_schema here");
        assert_eq!(error_message(r#"{"error": "plain"}"#), "plain");
        assert_eq!(error_message(r#"{"detail": "fastapi style"}"#), "fastapi style");
        assert_eq!(
            error_message("Bad Request:\n response_format unsupported"),
            "Bad Request: response_format unsupported"
        );
    }

    #[test]
    fn the_schema_goes_into_response_format() {
        let e = Endpoint { url: "http://x/v1/chat/completions".into(), model: "m".into(), api_key: None };
        let c = ClientConfig::default();
        let b = request_body(&e, &c, "p", b"png", Some(&json!({"type": "object"})));
        assert_eq!(b["response_format"]["type"], "json_schema");
        assert_eq!(b["response_format"]["json_schema"]["strict"], true);
        assert_eq!(b["response_format"]["json_schema"]["name"], SCHEMA_NAME);
        assert_eq!(b["response_format"]["json_schema"]["schema"]["type"], "object");
        assert!(request_body(&e, &c, "p", b"png", None).get("response_format").is_none());
    }
}
