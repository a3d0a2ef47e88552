//! The routes, and one WebSocket session: a reader task that applies controls (the
//! e-stop first, awaiting nothing) and a writer that forwards the broadcaster's states.

use super::commands::{self, Applied};
use super::guard::Refusal;
use super::{assets, App};
use axum::extract::ws::{Message, WebSocket, WebSocketUpgrade};
use axum::extract::{Query, State};
use axum::http::{header, HeaderMap, StatusCode, Uri};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use axum::Router;
use futures_util::{SinkExt, StreamExt};
use std::collections::HashMap;
use std::sync::atomic::Ordering;
use std::sync::Arc;
use tokio::sync::{mpsc, watch};

#[derive(Clone)]
struct Shared {
    app: Arc<App>,
    states: watch::Receiver<Arc<str>>,
}

/// The page's routes.
pub(crate) fn router(app: Arc<App>, states: watch::Receiver<Arc<str>>) -> Router {
    Router::new()
        .route("/ws", get(upgrade))
        .fallback(get(file))
        .with_state(Shared { app, states })
}

async fn file(uri: Uri) -> Response {
    assets::serve(uri.path())
}

fn header_str(h: &HeaderMap, name: header::HeaderName) -> Option<&str> {
    h.get(name).and_then(|v| v.to_str().ok())
}

async fn upgrade(
    State(shared): State<Shared>,
    headers: HeaderMap,
    Query(query): Query<HashMap<String, String>>,
    ws: WebSocketUpgrade,
) -> Response {
    let app = &shared.app;
    let host = header_str(&headers, header::HOST);
    let origin = header_str(&headers, header::ORIGIN);
    let token = query.get("token").map(String::as_str);
    match app.rule.check(host, origin, token) {
        Ok(()) => {}
        Err(Refusal::Token) => {
            app.counters.refused_token.fetch_add(1, Ordering::AcqRel);
            tracing::warn!(?origin, "control page: WebSocket refused (token)");
            return (StatusCode::UNAUTHORIZED, "a valid token is needed").into_response();
        }
        Err(Refusal::Origin) => {
            app.counters.refused_origin.fetch_add(1, Ordering::AcqRel);
            tracing::warn!(?origin, ?host, "control page: WebSocket refused (origin)");
            return (StatusCode::FORBIDDEN, "foreign origin").into_response();
        }
    }
    let (app, states) = (shared.app.clone(), shared.states.clone());
    let mut r = ws.on_upgrade(move |socket| session(socket, app, states));
    assets::secure(r.headers_mut());
    r
}

async fn session(socket: WebSocket, app: Arc<App>, mut states: watch::Receiver<Arc<str>>) {
    app.counters.connections.fetch_add(1, Ordering::AcqRel);
    app.counters.open.fetch_add(1, Ordering::AcqRel);
    let (mut sink, mut stream) = socket.split();
    let (reply_tx, mut reply_rx) = mpsc::channel::<String>(16);
    let hello = app.hello.clone();
    let writer = tokio::spawn(async move {
        if sink.send(Message::Text(hello.into())).await.is_err() {
            return;
        }
        states.mark_changed();
        loop {
            let text: String = tokio::select! {
                biased;
                reply = reply_rx.recv() => match reply {
                    Some(r) => r,
                    None => break,
                },
                changed = states.changed() => {
                    if changed.is_err() {
                        break;
                    }
                    let s = states.borrow_and_update().clone();
                    if s.is_empty() {
                        continue;
                    }
                    s.to_string()
                }
            };
            if sink.send(Message::Text(text.into())).await.is_err() {
                break;
            }
        }
        let _ = sink.close().await;
    });
    while let Some(Ok(msg)) = stream.next().await {
        let text = match msg {
            Message::Text(t) => t,
            Message::Close(_) => break,
            _ => continue,
        };
        // The e-stop is applied inside `apply`, before anything else is looked at.
        let received_ms = epoch_ms();
        match commands::apply(text.as_str(), &app.control, &app.cue) {
            Ok(Applied::EStop { sent_at_ms }) => {
                app.counters.applied.fetch_add(1, Ordering::AcqRel);
                if let Some(sent) = sent_at_ms.filter(|s| s.is_finite()) {
                    let transit = (received_ms - sent).max(0.0);
                    let _ = app.counters.estop_transit_bits.compare_exchange(
                        f64::NAN.to_bits(),
                        transit.to_bits(),
                        Ordering::AcqRel,
                        Ordering::Acquire,
                    );
                }
                tracing::warn!("control page: E-STOP");
            }
            Ok(Applied::Other) => {
                app.counters.applied.fetch_add(1, Ordering::AcqRel);
            }
            Err(e) => {
                app.counters.rejected.fetch_add(1, Ordering::AcqRel);
                let reply = serde_json::json!({"type": "error", "message": e}).to_string();
                let _ = reply_tx.try_send(reply);
            }
        }
    }
    drop(reply_tx);
    let _ = writer.await;
    app.counters.open.fetch_sub(1, Ordering::AcqRel);
}

/// Wall clock, epoch milliseconds (the page's `Date.now()` scale).
fn epoch_ms() -> f64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64() * 1e3)
}
