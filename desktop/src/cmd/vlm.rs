//! `gtpfa vlm`: build the prompt and image, ask an OpenAI-compatible VLM, save and parse the reply.

use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Context, Result};
use gtpfa::prior::parse_reply;

use super::prompt::{PromptInputs, prepare, sibling};
use crate::inputs;
use crate::stdout::outln;
use crate::vlm::{self, ClientConfig};

/// Arguments of `gtpfa vlm`.
#[derive(Debug, clap::Args)]
#[command(after_help = "\
Sends `POST {endpoint}/chat/completions` (OpenAI-compatible: the prompt as text, the Set-of-Mark
image as a base64 PNG data URL), saves the raw reply to --out and the mark table next to it, and
prints the five parsed fields.

Configuration: flags first, then the environment:
  --endpoint   GTPFA_VLM_BASE_URL, else OPENAI_BASE_URL   (e.g. http://localhost:8000/v1)
  --model      GTPFA_VLM_MODEL
  --api-key    GTPFA_VLM_API_KEY, else OPENAI_API_KEY     (optional: sent as a Bearer token)
HTTP 429/5xx, refused connections and timeouts are retried --retries times with doubling waits.

Exit codes: 0 the reply parses; 2 bad input: missing endpoint/model, bad flags or files, or a
reply that does not parse as a task prior (it is still saved to --out, so you can fix it by hand);
1 the call failed: server unreachable, HTTP error status, or an answer that is not a chat
completion.

Examples:
  gtpfa vlm --task pull-cube-tool --endpoint http://localhost:8000/v1 --model qwen2.5-vl --out reply.txt
  GTPFA_VLM_MODEL=gpt-4o OPENAI_API_KEY=... gtpfa vlm --task poke-cube --endpoint https://api.example/v1")]
pub struct Args {
    #[command(flatten)]
    pub inputs: PromptInputs,
    /// Base URL of the chat-completions API (`…/v1`); env GTPFA_VLM_BASE_URL or OPENAI_BASE_URL.
    #[arg(long)]
    pub endpoint: Option<String>,
    /// Model name; env GTPFA_VLM_MODEL.
    #[arg(long)]
    pub model: Option<String>,
    /// API key (Bearer token); env GTPFA_VLM_API_KEY or OPENAI_API_KEY.
    #[arg(long)]
    pub api_key: Option<String>,
    /// Where to save the raw reply.
    #[arg(long, short = 'o', default_value = "reply.txt")]
    pub out: PathBuf,
    /// Where to save the mark table; default: --out with extension .marks.json.
    #[arg(long)]
    pub marks_json: Option<PathBuf>,
    /// Also save the prompt sent (Markdown).
    #[arg(long)]
    pub save_prompt: Option<PathBuf>,
    /// Also save the image sent (PNG).
    #[arg(long)]
    pub save_image: Option<PathBuf>,
    /// Whole-request timeout, seconds.
    #[arg(long, default_value_t = 120.0)]
    pub timeout: f64,
    /// Retries after the first attempt (429, 5xx, connection errors).
    #[arg(long, default_value_t = 3)]
    pub retries: u32,
    /// Wait before the first retry, milliseconds (doubles each retry, at most 30 s).
    #[arg(long, default_value_t = 500)]
    pub backoff_ms: u64,
    /// Sampling temperature.
    #[arg(long, default_value_t = 0.0)]
    pub temperature: f32,
    /// `max_tokens` for the reply.
    #[arg(long)]
    pub max_tokens: Option<u32>,
}

/// Runs `gtpfa vlm`.
pub fn run(a: &Args) -> Result<()> {
    let endpoint =
        match vlm::endpoint(a.endpoint.as_deref(), a.model.as_deref(), a.api_key.as_deref(), |k| std::env::var(k).ok())
        {
            Ok(e) => e,
            Err(e) => return inputs::bad(e.to_string()),
        };
    if !(a.timeout.is_finite() && a.timeout > 0.0 && a.timeout <= 3600.0) {
        return inputs::bad(format!("--timeout must be in (0, 3600] seconds (got {})", a.timeout));
    }
    if !(a.temperature.is_finite() && (0.0..=2.0).contains(&a.temperature)) {
        return inputs::bad(format!("--temperature must be in [0, 2] (got {})", a.temperature));
    }
    inputs::in_range("--retries", a.retries, 0..=100, "")?;
    inputs::in_range("--backoff-ms", a.backoff_ms, 0..=600_000, " ms")?;
    if let Some(n) = a.max_tokens {
        inputs::in_range("--max-tokens", n, 1..=1_000_000, "")?;
    }
    let config = ClientConfig {
        timeout: Duration::from_secs_f64(a.timeout),
        connect_timeout: Duration::from_secs_f64(a.timeout.min(10.0)),
        retries: a.retries,
        backoff: Duration::from_millis(a.backoff_ms),
        temperature: a.temperature,
        max_tokens: a.max_tokens,
    };
    let p = prepare(&a.inputs)?;
    let marks_path = a.marks_json.clone().unwrap_or_else(|| sibling(&a.out, "marks.json"));
    if marks_path == a.out {
        return inputs::bad("--out and --marks-json must be different files");
    }
    crate::output::write_file(&marks_path, p.marks.to_json().as_bytes())?;
    if let Some(path) = &a.save_prompt {
        crate::output::write_file(path, p.prompt.as_bytes())?;
    }
    if let Some(path) = &a.save_image {
        crate::output::write_file(path, &p.png)?;
    }
    eprintln!(
        "asking {} ({}) with a {}-character prompt and a {}×{} image with {} marks…",
        endpoint.url,
        endpoint.model,
        p.prompt.chars().count(),
        p.size.0,
        p.size.1,
        p.marks.marks.len()
    );
    let reply = vlm::complete(&endpoint, &config, &p.prompt, &p.png)?;
    crate::output::write_file(&a.out, reply.content.as_bytes())?;
    outln!(
        "reply: {} (model {}, {} attempt(s))",
        a.out.display(),
        reply.model.as_deref().unwrap_or(&endpoint.model),
        reply.attempts
    )?;
    outln!("marks: {}", marks_path.display())?;
    if reply.content.trim().is_empty() {
        return inputs::bad(format!(
            "the VLM returned an empty reply (saved to {}), not a task prior: no `preferred_grasp_region` to read",
            a.out.display()
        ));
    }
    let parsed = parse_reply(&reply.content)
        .with_context(|| format!("the reply saved to {} is not a task prior", a.out.display()))?;
    let t = &parsed.text;
    for (k, v) in gtpfa::prior::FIELDS.iter().zip([
        &t.preferred_grasp_region,
        &t.forbidden_grasp_region,
        &t.optional_buffer_region,
        &t.geometric_rule,
        &t.explanation,
    ]) {
        outln!("  {k}: {v}")?;
    }
    if parsed.grounded.is_some() {
        outln!("  (the reply carries a grounded prior)")?;
    }
    for w in &parsed.warnings {
        eprintln!("warning: {w}");
    }
    Ok(())
}
