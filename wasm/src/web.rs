//! The web entry point: the inspector in a canvas through eframe's `WebRunner`.

use std::cell::RefCell;
use std::rc::Rc;

use gtpfa::pipeline::SelectionWeights;
use gtpfa_inspector::{Download, Inspector, Level};
use wasm_bindgen::prelude::*;

use crate::api::to_js;

/// Files the browser has finished reading: name and contents (or why it could not).
type Loaded = Rc<RefCell<Vec<(String, Result<Vec<u8>, String>)>>>;

/// The eframe app: the inspector plus the browser side of files (drops in, downloads out).
struct WebApp {
    inspector: Inspector,
    ctx: egui::Context,
    /// Dropped files arrive asynchronously (the browser reads them); they are opened on the
    /// next frame.
    loaded: Loaded,
}

impl eframe::App for WebApp {
    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        let dropped = ui.ctx().input(|i| i.raw.dropped_files.clone());
        for file in dropped {
            let path = file.path();
            let name =
                path.file_name().map_or_else(|| path.display().to_string(), |n| n.to_string_lossy().into_owned());
            let (loaded, ctx) = (Rc::clone(&self.loaded), self.ctx.clone());
            wasm_bindgen_futures::spawn_local(async move {
                let bytes = file.bytes_async().await;
                loaded.borrow_mut().push((name, bytes));
                ctx.request_repaint();
            });
        }
        let ready = std::mem::take(&mut *self.loaded.borrow_mut());
        for (name, bytes) in ready {
            match bytes {
                Ok(bytes) => {
                    // A bad file is reported in the page by the inspector itself.
                    let _ = self.inspector.open_file(&name, &bytes);
                }
                Err(e) => self.inspector.message(Level::Error, format!("{name}: the browser could not read it: {e}")),
            }
        }
        self.inspector.ui(ui);
        for d in self.inspector.take_downloads() {
            if let Err(e) = download(&d) {
                self.inspector.message(Level::Error, format!("{}: download failed: {e:?}", d.name));
            }
        }
    }

    fn as_any_mut(&mut self) -> Option<&mut dyn std::any::Any> {
        Some(self)
    }
}

/// Offers `d` as a download through a temporary object URL.
fn download(d: &Download) -> Result<(), JsValue> {
    let window = web_sys::window().ok_or("no window")?;
    let document = window.document().ok_or("no document")?;
    let parts = js_sys::Array::of1(&js_sys::Uint8Array::from(d.bytes.as_slice()));
    let options = web_sys::BlobPropertyBag::new();
    options.set_type(d.mime);
    let blob = web_sys::Blob::new_with_u8_array_sequence_and_options(&parts, &options)?;
    let url = web_sys::Url::create_object_url_with_blob(&blob)?;
    let a: web_sys::HtmlAnchorElement = document.create_element("a")?.dyn_into()?;
    a.set_href(&url);
    a.set_download(&d.name);
    a.click();
    web_sys::Url::revoke_object_url(&url)
}

/// The inspector in a canvas, with a handle for the page's JavaScript (file picker, tests).
#[wasm_bindgen]
pub struct WebHandle {
    runner: eframe::WebRunner,
}

impl std::fmt::Debug for WebHandle {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("WebHandle").field("panicked", &self.runner.has_panicked()).finish()
    }
}

#[wasm_bindgen]
impl WebHandle {
    /// A handle; call `start` to run it in a canvas.
    #[wasm_bindgen(constructor)]
    #[allow(clippy::new_without_default)]
    pub fn new() -> Self {
        eframe::WebLogger::init(log::LevelFilter::Warn).ok();
        Self { runner: eframe::WebRunner::new() }
    }

    /// Runs the inspector in `canvas`, starting on built-in `task` with `n` sampled candidates.
    pub async fn start(&self, canvas: web_sys::HtmlCanvasElement, task: String, n: usize) -> Result<(), JsValue> {
        self.runner
            .start(
                canvas,
                eframe::WebOptions::default(),
                Box::new(move |cc| {
                    let format = cc.wgpu_render_state.as_ref().map(|rs| rs.target_format);
                    let inspector = Inspector::new(&task, n, format)?;
                    Ok(Box::new(WebApp { inspector, ctx: cc.egui_ctx.clone(), loaded: Loaded::default() }))
                }),
            )
            .await
    }

    /// Stops the inspector and frees the canvas.
    pub fn destroy(&self) {
        self.runner.destroy();
    }

    /// Whether the app panicked (the page then shows the panic message).
    #[wasm_bindgen(js_name = hasPanicked)]
    pub fn has_panicked(&self) -> bool {
        self.runner.has_panicked()
    }

    /// The panic message, if the app panicked.
    #[wasm_bindgen(js_name = panicMessage)]
    pub fn panic_message(&self) -> Option<String> {
        self.runner.panic_summary().map(|s| s.message())
    }

    fn with_app<R>(&self, f: impl FnOnce(&mut WebApp) -> R) -> Result<R, JsError> {
        let mut app = self.runner.app_mut::<WebApp>().ok_or_else(|| JsError::new("the inspector is not running"))?;
        let r = f(&mut app);
        app.ctx.request_repaint();
        Ok(r)
    }

    /// Opens a file (candidates, object or prior, by name and contents) as if dropped on the
    /// page. Bad files throw, and the page shows the message and keeps what it had.
    #[wasm_bindgen(js_name = openFile)]
    pub fn open_file(&self, name: &str, bytes: &[u8]) -> Result<String, JsError> {
        self.with_app(|app| app.inspector.open_file(name, bytes))?
            .map(|kind| format!("{kind:?}").to_lowercase())
            .map_err(|e| JsError::new(&e.to_string()))
    }

    /// Switches to a built-in task (with freshly sampled candidates).
    #[wasm_bindgen(js_name = loadTask)]
    pub fn load_task(&self, task: &str) -> Result<(), JsError> {
        self.with_app(|app| app.inspector.load_task(task))?.map_err(|e| JsError::new(&e.to_string()))
    }

    /// Sets λ and β as the sliders would.
    #[wasm_bindgen(js_name = setWeights)]
    pub fn set_weights(&self, lambda: f32, beta: f32) -> Result<(), JsError> {
        self.with_app(|app| app.inspector.session.set_weights(SelectionWeights { lambda, beta }))
    }

    /// Turns the prior's rules with this code on or off, as the toggles would.
    #[wasm_bindgen(js_name = setRuleEnabled)]
    pub fn set_rule_enabled(&self, code: &str, on: bool) -> Result<(), JsError> {
        self.with_app(|app| app.inspector.session.set_rule_enabled_by_code(code, on))?
            .map_err(|e| JsError::new(&e.to_string()))
    }

    /// Picks a candidate (as a click on its row or gripper would).
    #[wasm_bindgen(js_name = pick)]
    pub fn pick(&self, index: Option<usize>) -> Result<(), JsError> {
        self.with_app(|app| app.inspector.picked = index)
    }

    /// The page's current results (what the views show), as in `Pipeline.run()`.
    pub fn summary(&self) -> Result<JsValue, JsError> {
        let s = self.with_app(|app| {
            app.inspector.update();
            app.inspector.session.summary()
        })?;
        to_js(&s)
    }

    /// Timings of the last frame: `{ update_ms, frame_ms }` (pipeline update; whole `ui`).
    pub fn timing(&self) -> Result<JsValue, JsError> {
        let t = self.with_app(|app| app.inspector.timing)?;
        to_js(&serde_json::json!({ "update_ms": t.update_ms, "frame_ms": t.frame_ms }))
    }

    /// Messages shown in the page: `[{ level, text }]`.
    pub fn messages(&self) -> Result<JsValue, JsError> {
        let m = self.with_app(|app| {
            app.inspector
                .messages
                .iter()
                .map(|m| serde_json::json!({ "level": format!("{:?}", m.level).to_lowercase(), "text": m.text }))
                .collect::<Vec<_>>()
        })?;
        to_js(&m)
    }

    /// The grounding explanation the prior panel shows, a line per field (as `Pipeline.explain()`
    /// and `gtpfa filter --explain`).
    pub fn explain(&self) -> Result<String, JsError> {
        self.with_app(|app| {
            let lines = gtpfa_inspector::panels::explanation_lines(&app.inspector.session);
            lines.iter().map(|l| format!("{l}\n")).collect::<String>()
        })
    }

    /// The prior's warnings, as the prior panel shows them.
    pub fn warnings(&self) -> Result<Vec<String>, JsError> {
        self.with_app(|app| app.inspector.session.prior().warnings.clone())
    }

    /// Whether the 3D view tints the object by the prior's regions; `on` sets it first when given.
    #[wasm_bindgen(js_name = showRegions)]
    pub fn show_regions(&self, on: Option<bool>) -> Result<bool, JsError> {
        self.with_app(|app| {
            if let Some(on) = on {
                app.inspector.view.show_regions = on;
            }
            app.inspector.view.show_regions
        })
    }

    /// Sets how many candidates the 3D view draws (the top `n` by S; 200 by default, 0 hides
    /// them) and returns the number it drew before. For tests and benchmarks: all is the worst case.
    #[wasm_bindgen(js_name = setMaxShown)]
    pub fn set_max_shown(&self, n: usize) -> Result<usize, JsError> {
        self.with_app(|app| std::mem::replace(&mut app.inspector.view.max_shown, n))
    }

    /// The kept candidates as `.npy` bytes (the page's "Export kept" without the download).
    #[wasm_bindgen(js_name = keptNpy)]
    pub fn kept_npy(&self) -> Result<Vec<u8>, JsError> {
        self.with_app(|app| {
            app.inspector.update();
            app.inspector.session.kept_npy(app.inspector.export_without_buffer)
        })
    }

    /// The report JSON (the page's "Export report" without the download).
    #[wasm_bindgen(js_name = reportJson)]
    pub fn report_json(&self) -> Result<String, JsError> {
        self.with_app(|app| {
            app.inspector.update();
            app.inspector.session.report_json()
        })
    }
}
