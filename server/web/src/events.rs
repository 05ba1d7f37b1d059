//! `GET /api/studies/{id}/events`: the study's live events over a WebSocket, as JSON text
//! messages ([`StudyEvent`]): a `state` message first, then `evaluation`, `generation` and
//! `state` messages as they happen. A client too slow to keep up is sent a fresh `state`
//! message instead of the events it missed (it then refetches `/evaluations?after=...`).
//! The stream ends when the study is deleted or the server shuts down.

use std::sync::Arc;

use axum::extract::ws::{
    Message, WebSocket, WebSocketUpgrade, rejection::WebSocketUpgradeRejection,
};
use axum::extract::{Path, State};
use axum::http::StatusCode;
use axum::response::Response;
use tokio::sync::broadcast::error::RecvError;

use crate::api::parse_id;
use crate::api::studies::read_store;
use crate::error::{ApiError, blocking};
use crate::manager::StudyEvent;
use crate::state::AppState;

/// Upgrades to the event stream of a study (404 for an unknown study, before upgrading).
pub async fn events(
    State(state): State<Arc<AppState>>,
    Path(id): Path<String>,
    upgrade: Result<WebSocketUpgrade, WebSocketUpgradeRejection>,
) -> Result<Response, ApiError> {
    let id = parse_id(&id, "id")?;
    let upgrade = upgrade.map_err(|e| {
        ApiError::new(
            StatusCode::UPGRADE_REQUIRED,
            format!("this route is a WebSocket; connect with a WebSocket client ({e})"),
        )
    })?;
    let st = Arc::clone(&state);
    blocking(move || Ok(read_store(&st)?.study(id)?)).await?;
    Ok(upgrade.on_upgrade(move |socket| stream(state, id, socket)))
}

async fn current_state(state: &Arc<AppState>, id: i64) -> Option<StudyEvent> {
    let st = Arc::clone(state);
    blocking(move || {
        let store = read_store(&st)?;
        Ok(StudyEvent::State(st.manager.state_event(&store, id)?))
    })
    .await
    .ok()
}

async fn send(socket: &mut WebSocket, event: &StudyEvent) -> bool {
    match serde_json::to_string(event) {
        Ok(text) => socket.send(Message::Text(text.into())).await.is_ok(),
        Err(_) => false,
    }
}

async fn stream(state: Arc<AppState>, id: i64, mut socket: WebSocket) {
    // Subscribe before reading the state, so nothing between the two is missed.
    let mut events = state.manager.subscribe(id);
    let mut closing = state.manager.closing();
    let Some(first) = current_state(&state, id).await else {
        return;
    };
    if !send(&mut socket, &first).await {
        return;
    }
    loop {
        tokio::select! {
            event = events.recv() => match event {
                Ok(event) => {
                    if !send(&mut socket, &event).await {
                        return;
                    }
                }
                Err(RecvError::Lagged(_)) => {
                    let Some(event) = current_state(&state, id).await else { break };
                    if !send(&mut socket, &event).await {
                        return;
                    }
                }
                // The study was deleted.
                Err(RecvError::Closed) => break,
            },
            incoming = socket.recv() => match incoming {
                // Pings are answered by the WebSocket layer; other client messages mean nothing here.
                Some(Ok(Message::Close(_))) | None | Some(Err(_)) => return,
                Some(Ok(_)) => {}
            },
            _ = async { let _ = closing.wait_for(|&c| c).await; } => break,
        }
    }
    let _ = socket.send(Message::Close(None)).await;
}
